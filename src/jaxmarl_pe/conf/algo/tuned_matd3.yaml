# A candidate general preset (issue 30, experiments/preset_study.py): the Table 1 preset `tuned` (lr 5e-3, h(Q),
# reward x10) with MATD3's twin critics and delayed actor updates (Ackermann et al. 2019; no target-policy
# smoothing: the target actions are Gumbel-softmax samples already). Screened so far
# (experiments/results/preset_study.md): deception holds everywhere screened (N = 2 DDPG v DDPG AG 89.3%, N = 2
# MADDPG v MADDPG 67.7%, N = 4 MADDPG v MADDPG 83.7%, 5 seeds each), but Table 1 reaches 85.8% over 10 seeds (one
# seed at 34.5%): the delay halves the actor steps of 25,000 episodes; navigation N = 3 avg_dist 0.707 against the
# faithful 0.665 (3 seeds). Not the default (that is tuned_matd3_bound, conf/train.yaml).
defaults:
  - tuned
  - _self_
num_critics: 2                # twin critics, y from the smaller target critic
policy_delay: 2               # actor and target updates every 2nd round
