name: ensemble_tag
hidden: 128          # the original ensemble trainer's MLP width (2 layers)
env:  # defaults of its __init__ arguments; their meanings: the module's spec (--help)
  num_prey: 1
  num_predators: 4
  num_obstacles: 1
