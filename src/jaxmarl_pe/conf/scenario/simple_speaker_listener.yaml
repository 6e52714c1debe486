name: simple_speaker_listener
hidden: 64          # MLP width of actors and critics: a width (2 layers) or a list of widths
env:
  shared_reward: null   # null: the variant's (paper: shared sum -2d^2); false: the 2017 reward, -d^2 each
  distance_reward: squared   # squared (-d^2, the paper) | linear (-d: another task, a probe only)
