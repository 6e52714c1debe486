# IPPO (Yu et al. 2022): PPO-clip per agent with V(o_i), at the MAPPO paper's MPE settings (marlbenchmark/on-policy).
# Sources: on-policy's onpolicy/config.py defaults and its MPE scripts train_mpe_{spread,comm,reference}.sh.
# Not here (documented in jaxmarl_pe/algos/ppo.py): its recurrent policy (rmappo) and
# the Huber value loss (delta 10, on normalised values: nearly the squared error). Its network is on-policy's (the
# last three settings); with both of them false, openai's MLP, as these presets had before 2026-12-25.
lr: 0.0007                      # Adam learning rate of the policy and the value network (the MPE scripts: --lr 7e-4 --critic_lr 7e-4)
gamma: 0.99                     # discount (on-policy config.py: gamma 0.99)
grad_clip: 10.0                 # gradient norm bound (config.py: max_grad_norm 10, each network)
clip_mode: per_tensor           # per_tensor: each tensor on its own, so V's large early gradients never scale the policy's (on-policy clips each network) | global
batch_episodes: 125             # whole episodes per update (the MPE scripts: 128 rollout threads x episode_length 25; 125 so that 25,000 episodes hold whole batches)
advantage: gae                  # gae: GAE(lambda) with the learned V (config.py: use_gae) | returns
baseline: value                 # advantage=returns only: none | value
gae_lambda: 0.95                # GAE lambda (config.py: gae_lambda 0.95)
normalize_advantage: true       # z-score the batch's advantages (on-policy normalises them over the whole buffer)
entropy_coef: 0.01              # weight of the policy entropy bonus (config.py: entropy_coef 0.01)
objective: clipped              # clipped: PPO's -mean(min(r A, clip(r, 1 -+ clip_eps) A)) | vanilla | kl_penalty
epochs: 15                      # passes over each batch (config.py and the comm and reference scripts: ppo_epoch 15; the spread script: 10)
kl_target: 0.01                 # kl_penalty only: the KL the adaptive beta aims at
kl_beta: 1.0                    # kl_penalty only: the initial beta
clip_eps: 0.2                   # objective=clipped: the ratio's bound (config.py: clip_param 0.2)
value_clip: 0.2                 # > 0: V's change from its pre-update value clipped in its loss (use_clipped_value_loss, clip_param); 0: plain squared error
minibatches: 1                  # Adam steps per epoch, each on a random share of the batch (the MPE scripts: num_mini_batch 1; the paper's Suggestion 3)
share_params: true              # one policy and one V per group from all its agents' samples (share_policy, true for spread and reference; comm's speaker and listener are groups of one)
value_norm: true                # V fits targets z-scored by running moments (use_valuenorm, the paper's Suggestion 1)
time_limit: terminal            # terminal: no bootstrap at the 25th step (on-policy's MPE ends episodes with done) | bootstrap: V of the next observation
orthogonal: true                # orthogonal weights, gain sqrt 2 hidden and policy_gain for the policy head (on-policy: use_orthogonal true); false: openai's Glorot-uniform
policy_gain: 0.01               # orthogonal only: the policy head's gain (the MPE scripts: --gain 0.01)
layer_norm: true                # LayerNorm on the input and after each hidden ReLU (on-policy's MLPBase, use_feature_normalization true)
