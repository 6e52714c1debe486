name: simple_adversary
hidden: 64          # MLP width of actors and critics: a width (2 layers) or a list of widths
env:  # defaults of its __init__ arguments; their meanings: the module's spec (--help)
  N: 2
  adversary_term: true
