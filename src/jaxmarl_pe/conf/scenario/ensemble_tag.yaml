name: ensemble_tag
hidden: 128          # the original ensemble trainer's MLP width (2 layers)
env:
  num_prey: 1          # the adversary team (2017 naming, and the paper's Table 6)
  num_predators: 4     # the good team
  num_obstacles: 1     # landmarks of size 0.2
