# openai/maddpg, faithful: every switch at the original's behaviour.
lr: 0.01
gamma: 0.95
tau: 0.01
grad_clip: 0.5
clip_mode: per_tensor           # per_tensor (TF clip_by_norm per variable) | global
logit_reg: 0.001
actor_other_actions: replay     # replay (openai) | current (EPyMARL, maddpg-pytorch)
update_order: sequential        # sequential (openai) | simultaneous
hard_gumbel: false              # straight-through Gumbel-softmax
action_mode: discrete           # discrete (Gumbel-softmax) | continuous (sigmoid + Gaussian noise)
explore_std: 0.1
