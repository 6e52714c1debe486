# First-order TRPO (the paper's Table 1 baseline): adaptive-KL-penalised surrogate, 10 Adam epochs on each batch of 50 episodes.
lr: 0.01                        # Adam learning rate of the policy and the value network
gamma: 0.95                     # discount
grad_clip: 0.5                  # gradient norm bound (see clip_mode)
clip_mode: per_tensor           # per_tensor (as openai's MADDPG) | global
batch_episodes: 50              # whole episodes per update (the appendix: "a batch size of 50" for TRPO)
advantage: gae                  # gae: GAE(lambda) with the learned V, bootstrapped at the time limit | returns
baseline: value                 # advantage=returns only: none | value
gae_lambda: 1.0                 # GAE lambda: 1 the bootstrapped return minus V (rllab TRPO's default)
normalize_advantage: true       # z-score the batch's advantages (rllab's center_adv)
entropy_coef: 0.0               # weight of the policy entropy bonus
objective: kl_penalty           # kl_penalty: -mean(ratio A) + beta KL(old || new), beta adapted to kl_target | vanilla
epochs: 10                      # full-batch Adam steps per update
kl_target: 0.01                 # the KL the adaptive beta aims at (rllab TRPO's step size)
kl_beta: 1.0                    # the initial beta
