# REINFORCE (the paper's Table 1 baseline): Monte-Carlo returns, a batch of 1024 episodes per update, no baseline.
lr: 0.01                        # Adam learning rate of the policy and the value network (fitted to G_t, unused without a baseline)
gamma: 0.95                     # discount
grad_clip: 0.5                  # gradient norm bound (see clip_mode)
clip_mode: per_tensor           # per_tensor (as openai's MADDPG) | global
batch_episodes: 1024            # whole episodes collected with one policy before each update (the appendix's batch)
advantage: returns              # returns: the Monte-Carlo reward-to-go G_t, cut at the episode's end | gae
baseline: none                  # none | value: G_t - V(o_t), V fitted to G_t
gae_lambda: 0.0                 # GAE's lambda (advantage=gae only)
normalize_advantage: false      # z-score the batch's advantages
entropy_coef: 0.0               # weight of the policy entropy bonus
objective: vanilla              # vanilla: -mean(log pi(a|o) A) | kl_penalty (first-order TRPO)
epochs: 1                       # full-batch Adam steps per update
kl_target: 0.01                 # kl_penalty only: the KL the adaptive beta aims at
kl_beta: 1.0                    # kl_penalty only: the initial beta
