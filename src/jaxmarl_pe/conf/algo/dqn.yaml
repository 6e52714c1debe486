# Independent DQN (the paper's Table 1 baseline): the MADDPG protocol's shared values, epsilon-greedy exploration.
lr: 0.01                        # Adam learning rate of the Q networks
gamma: 0.95                     # discount
tau: 0.01                       # Polyak rate of the target networks (after each step)
grad_clip: 0.5                  # gradient norm bound (see clip_mode)
clip_mode: per_tensor           # per_tensor (as openai's MADDPG) | global
eps_start: 1.0                  # epsilon-greedy: epsilon before the first update round
eps_end: 0.05                   # epsilon after the decay
eps_decay: 0.5                  # fraction of the run's update rounds over which epsilon falls linearly
double_q: false                 # y from the target network at the online argmax (double DQN)
