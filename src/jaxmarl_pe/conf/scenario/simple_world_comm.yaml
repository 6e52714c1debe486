name: simple_world_comm
hidden: 64          # MLP width (2 layers)
env: 
  num_good: 2
  num_adversaries: 4
  num_obstacles: 1
  num_food: 2
  num_forests: 2
