name: simple_adversary
hidden: 64          # MLP width (2 layers)
env: 
  N: 2
