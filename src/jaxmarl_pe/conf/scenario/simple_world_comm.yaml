name: simple_world_comm
hidden: 64          # MLP width of actors and critics: a width (2 layers) or a list of widths
env:  # defaults of its __init__ arguments; their meanings: the module's spec (--help)
  num_good: 2
  num_adversaries: 4
  num_obstacles: 1
  num_food: 2
  num_forests: 2
