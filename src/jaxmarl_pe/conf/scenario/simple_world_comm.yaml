name: simple_world_comm
hidden: 64          # MLP width of actors and critics: a width (2 layers) or a list of widths
env: 
  num_good: 2          # good agents
  num_adversaries: 4   # adversaries, the leader included
  num_obstacles: 1     # obstacles
  num_food: 2          # food landmarks
  num_forests: 2       # forests (hide agents from the adversaries)
