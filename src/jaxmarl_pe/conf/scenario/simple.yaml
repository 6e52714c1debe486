name: simple
hidden: 64          # MLP width (2 layers)
env: {}
