name: simple_tag
hidden: 128          # MLP width of actors and critics: a width (2 layers) or a list of widths
env:  # defaults of its __init__ arguments; their meanings: the module's spec (--help)
  num_good: 1
  num_adversaries: 3
  num_obstacles: 2     # the paper's Table 3: 3
  good_max_speed: 1.3
  good_accel: 4.0
  shaped: false
