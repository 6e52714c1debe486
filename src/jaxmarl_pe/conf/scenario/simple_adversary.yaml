name: simple_adversary
hidden: 64          # MLP width of actors and critics: a width (2 layers) or a list of widths
env: 
  N: 2              # good agents (and landmarks)
