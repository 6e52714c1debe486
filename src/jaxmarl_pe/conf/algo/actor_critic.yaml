# Actor-Critic (the paper's Table 1 baseline): one-step TD advantage with a learned state value, a batch of 1024 episodes per update.
lr: 0.01                        # Adam learning rate of the policy and the value network
gamma: 0.95                     # discount
grad_clip: 0.5                  # gradient norm bound (see clip_mode)
clip_mode: per_tensor           # per_tensor (as openai's MADDPG) | global
batch_episodes: 1024            # whole episodes collected with one policy before each update (the appendix's batch)
advantage: gae                  # gae: GAE(lambda) with the learned V, bootstrapped at the time limit | returns
baseline: value                 # advantage=returns only: none | value
gae_lambda: 0.0                 # GAE lambda: 0 the one-step TD advantage r + gamma V(o') - V(o), 1 the bootstrapped return
normalize_advantage: false      # z-score the batch's advantages
entropy_coef: 0.0               # weight of the policy entropy bonus
objective: vanilla              # vanilla: -mean(log pi(a|o) A) | kl_penalty (first-order TRPO)
epochs: 1                       # full-batch Adam steps per update
kl_target: 0.01                 # kl_penalty only: the KL the adaptive beta aims at
kl_beta: 1.0                    # kl_penalty only: the initial beta
