# Defaults of `python -m jaxmarl_pe.train`: the paper's protocol (openai/maddpg experiments/train.py), learnt by
# issue 30's general preset; openai's released recipe is `algo=maddpg`.
defaults:
  - scenario: simple_speaker_listener   # the scenario and its paper defaults (team sizes, MLP width)
  - algo: tuned_matd3_bound             # the learner's preset (issue 30's general preset); algo=maddpg: openai's recipe
  - _self_

variant: paper          # paper (openai MPE 83ba4d1) | mpe2 (mpe2 1.1.1)
good: maddpg            # algorithm of the good team: maddpg | ddpg | dqn | reinforce | actor_critic | trpo
adversary: maddpg       # algorithm of the adversary team, the same choices (one family per run: maddpg with ddpg, or one other)
good_ensemble: 1        # sub-policies per good agent (paper Sec. 4.3; one drawn per episode, shared by the team); 1: a single policy
adversary_ensemble: 1   # sub-policies per adversary (Sec. 4.3: K=3 keep-away and navigation, K=2 predator-prey)
episodes: 25000         # training episodes of 25 steps, over all envs of one seed
num_envs: 1             # parallel environments per seed
num_seeds: 1            # independent runs vmapped in one program
seed: 0                 # seed of the first run; run k uses seed + k
devices: auto           # devices the seed axis is split over: auto (the most that divide num_seeds) | a count
batch_size: 1024        # minibatch transitions per agent update (replay learners; on-policy ones ignore it)
buffer_size: 1000000    # replay capacity in transitions (replay learners; on-policy ones ignore it)
update_every: 100       # transitions between update rounds (openai: t % 100 == 0) (replay learners; on-policy ones ignore it)
warmup: 25600           # transitions before the first update (openai: batch_size * max_episode_len) (replay learners; on-policy ones ignore it)
log_every: 1000         # episodes per training iteration (one jitted lax.scan), rounded to num_envs
checkpoint_every: 5000  # episodes between checkpoints (rounded up to whole iterations; the end is always saved)
checkpoint_async: true  # write checkpoints in the background from a copy of the state (peak memory 2x the state); false: training waits for the write, no copy
save_buffer: true       # include the replay buffer in checkpoints (exact resume); false: a resume refills it to warmup before updating
run_dir: null           # default: runs/<scenario>-<variant>-<good>-<adversary>-s<seed>x<num_seeds>-<time>; one holding a run is refused
resume: null            # a run directory to continue from its last checkpoint (the only way to continue a run)
tensorboard: true       # also write TensorBoard event files under <run_dir>/tb/
progress: true          # a progress bar on stderr
render: true            # at the end, a GIF of two episodes of the first seed (<run_dir>/episodes_seed<s>.gif); false: none
eval_episodes: 1000     # at the end, evaluate the final policies over this many episodes per seed (eval_stochastic.json); 0: none
