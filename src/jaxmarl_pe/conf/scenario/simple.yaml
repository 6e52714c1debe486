name: simple
hidden: 64          # MLP width of actors and critics: a width (2 layers) or a list of widths
env: {}
