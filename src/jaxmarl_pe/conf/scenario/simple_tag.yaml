name: simple_tag
hidden: 128          # MLP width (2 layers)
env: 
  num_good: 1
  num_adversaries: 3
  num_obstacles: 2
