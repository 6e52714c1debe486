# The later-work choices in one place (each is a documented switch of algo/maddpg).
defaults:
  - maddpg
  - _self_
actor_other_actions: current
update_order: simultaneous
clip_mode: global
