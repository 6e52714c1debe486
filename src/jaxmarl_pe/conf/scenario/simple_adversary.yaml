name: simple_adversary
hidden: 64          # MLP width of actors and critics: a width (2 layers) or a list of widths
env: 
  N: 2              # good agents (and landmarks)
  adversary_term: true  # the good agents' + d_adv reward term (openai's); false: -min_i d_i only (a lever)
