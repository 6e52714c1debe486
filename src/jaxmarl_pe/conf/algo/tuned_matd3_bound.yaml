# The default preset of `python -m jaxmarl_pe.train` and `make train` (conf/train.yaml): issue 30's general preset.
# It is `tuned_matd3` (tuned + MATD3's twin critics and delayed actor updates, experiments/preset_study.py) with y
# also clipped to the range of the rewards seen, [min(0, r_lo), max(0, r_hi)] / (1 - gamma). Screened
# (experiments/results/preset_study.md): Table 1 88.0% over 10 seeds (seeds 1-9 at 87.6-96.7%, seed 0 at 36.5% as
# under tuned_matd3); deception N = 2 DDPG v DDPG AG 93.6% (5 seeds, none collapsed). Every critic screened under
# tuned_matd3 is within a factor 2 of the Monte-Carlo return it learns (experiments/results/critic_honesty.md). No
# case screened collapses under it; where it stands on each of issue 30's targets is docs/reproduction/one-preset.md.
# openai's released recipe is `algo=maddpg`, which the committed results' faithful rows name.
defaults:
  - tuned_matd3
  - _self_
target_bound: reward_range    # y clipped to the learnt rewards' range / (1 - gamma)
