name: simple_spread
hidden: 128          # MLP width of actors and critics: a width (2 layers) or a list of widths
env: 
  N: 3              # agents (and landmarks)
