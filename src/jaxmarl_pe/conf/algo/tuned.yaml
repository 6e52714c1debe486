# The Table 1 preset: MADDPG that learns cooperative communication within the paper's 25,000 episodes.
# Not openai's code: each line is a documented learner switch, chosen by the 10-seed study of
# experiments/table1_study.py (results: experiments/results/table1_study.md). The task is unchanged:
# the reward -d^2, the scenario and the paper protocol (cadence, batch, buffer, episodes) as they are.
defaults:
  - maddpg
  - _self_
lr: 0.005                 # Adam 5e-3 instead of 1e-2 (with h(Q), 1e-2 leaves 3 of 10 seeds at the centroid)
value_transform: sqrt     # the critic learns h(Q): resolves Q near the goal, where -d^2 is flat
reward_scale: 10.0        # moves h's linear region (|Q| < 1) closer to the goal
