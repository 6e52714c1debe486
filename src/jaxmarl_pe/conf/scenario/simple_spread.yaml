name: simple_spread
hidden: 128          # MLP width of actors and critics: a width (2 layers) or a list of widths
env:  # defaults of its __init__ arguments; their meanings: the module's spec (--help)
  N: 3
