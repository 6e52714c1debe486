name: simple_speaker_listener
hidden: 64          # MLP width (2 layers)
env: {}
