# A candidate general preset (issue 30, experiments/preset_study.py): the Table 1 preset `tuned` (lr 5e-3, h(Q),
# reward x10) with twin critics and the reward-range bound on y, against its value overestimate. Not openai's code:
# each line is a documented learner switch. Screened so far (experiments/results/preset_study.md): Table 1 90.6% over
# 10 seeds; deception N = 2 over 5 seeds, AG 83.2% for DDPG v DDPG (tuned 3.0%, faithful 29.8%) and 58.0% for
# MADDPG v MADDPG (faithful 69.0%). Not the default (tuned_matd3_bound is): the paper's protocol on every table is
# still to run.
defaults:
  - tuned
  - _self_
num_critics: 2                # twin critics, y from the smaller target critic (MATD3's clipped minimum)
target_bound: reward_range    # y clipped to [min(0, r_lo), max(0, r_hi)] / (1 - gamma), the learnt rewards' range
