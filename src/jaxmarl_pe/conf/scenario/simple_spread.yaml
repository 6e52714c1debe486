name: simple_spread
hidden: 128          # MLP width (2 layers)
env: 
  N: 3
