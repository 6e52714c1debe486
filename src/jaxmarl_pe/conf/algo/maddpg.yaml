# openai/maddpg, faithful: every switch at the original's behaviour (openai's released recipe; not the default preset).
# The committed results' faithful rows and the learner pin name it; conf/train.yaml's default is tuned_matd3_bound.
lr: 0.01                        # Adam learning rate of actors and critics
gamma: 0.95                     # discount
tau: 0.01                       # Polyak rate of the target networks
grad_clip: 0.5                  # gradient norm bound (see clip_mode)
clip_mode: per_tensor           # per_tensor (TF clip_by_norm per variable) | global
logit_reg: 0.001                # weight of mean(logits^2) in the actor loss
message_logit_reg: 0.0          # extra weight of mean(message logits^2) for agents that speak
message_logit_decay: constant   # constant | linear (message_logit_reg down to 0 at the last round)
actor_other_actions: replay     # replay (openai) | current (EPyMARL, maddpg-pytorch)
update_order: sequential        # sequential (openai) | simultaneous
hard_gumbel: false              # straight-through Gumbel-softmax
action_mode: discrete           # discrete (Gumbel-softmax) | continuous (sigmoid + Gaussian noise)
explore_std: 0.1                # Gaussian exploration std of action_mode=continuous
target_init: independent        # independent (openai: targets own random init) | copy
target_actions: sample          # sample (openai: Gumbel sample of the target actors) | argmax
target_update: per_agent        # per_agent (openai: right after each agent's step) | after_round
reward_scale: 1.0               # the critic learns reward_scale * r
reward_norm: none               # none | batch (minibatch z-score) | buffer (z-score over the replay)
q_reg: 0.0                      # critic loss + q_reg * mean(Q^2) (pre-release trainer: 1e-3)
num_critics: 1                  # 2: MATD3 twin critics (min target)
twin_min_weight: 1.0            # twins: y from w min + (1 - w) mean of the target critics (WD3: 0.5)
policy_delay: 1                 # actor + target updates every k rounds (MATD3: 2)
gumbel_temp: 1.0                # Gumbel-softmax temperature
lr_decay: constant              # constant | linear (to lr * lr_end_frac at the last round)
lr_end_frac: 0.1                # final lr of lr_decay=linear, as a fraction of lr
value_transform: none           # none | sqrt (the critic learns h(Q), Pohlen et al. 2018)
actor_objective: critic         # critic (openai: ascend the critic's output) | q (ascend h^-1(output) / reward_scale, Q in the reward's units)
infer_policies: false           # Sec. 4.2: each MADDPG agent fits the others' policies and its target y uses the fits
infer_entropy: 0.001            # lambda, the weight of the fits' entropy bonus (paper: 1e-3)
infer_window: 100               # each fit step uses this many newest transitions (the pre-release code: 100)
target_bound: none              # none | reward_range: y clipped to [min(0, r_lo), max(0, r_hi)] / (1 - gamma), the learnt rewards' range so far
critic_norm: none                # none | popart: the critic learns (Q - mu) / sigma, running moments of its targets (van Hasselt et al. 2016)
popart_beta: 0.0003             # step size of critic_norm=popart's running moments
good_lr: null                   # Adam learning rate of the good team's actors and critics (and policy fits); null: lr
adversary_lr: null              # the same for the adversary team; null: lr
good_tau: null                  # Polyak rate of the good team's target networks (and fits' targets); null: tau
adversary_tau: null             # the same for the adversary team; null: tau
good_critic_hidden: null        # MLP widths of the good team's critics: a width (at the actors' depth) or a list; null: scenario.hidden
adversary_critic_hidden: null   # the same for the adversary team's critics; null: scenario.hidden
