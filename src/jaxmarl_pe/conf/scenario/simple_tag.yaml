name: simple_tag
hidden: 128          # MLP width (2 layers)
env: 
  num_good: 1
  num_adversaries: 3
  num_obstacles: 2
  good_max_speed: 1.3  # the prey's max speed (predators 1.0): the paper's PP1; 2.0 is its PP2
