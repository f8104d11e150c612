# PPO on SafeShield/DrawLetterShielded-v0, letter M, the default scenario (the co-worker of
# configs/env/default.yaml) under the default shield:
#   safeshield train --algo ppo --config ppo_M_shield --seed S
# The hyperparameters of ppo.yaml; only the budget (n_timesteps), the evaluation (every 5 PPO
# updates, 10 episodes, the best model by success), the human (placement jittered at every reset,
# so evaluation episodes differ) and the reward's success bonus differ. ppo_M_nohuman.yaml is the same run
# without human and shield (and without jitter and bonus: it learned without them).
#
# The hyperparameters are in rl-baselines3-zoo's format, keyed by env id, so this file is also
# rl_zoo3's --conf-file (it reads only the block of its --env and ignores the other sections):
#   python -m rl_zoo3.train --algo ppo --env SafeShield/DrawLetter-v0 \
#       --gym-packages safeshield_env --conf-file configs/train/ppo.yaml
# `safeshield train` uses the SafeShield/DrawLetterShielded-v0 block when the shield is on (here
# the same block, a YAML alias) and adds the env:, shield: and train: sections below.
base: ppo
SafeShield/DrawLetter-v0: &hyperparams
  n_timesteps: 307200             # 150 PPO updates of 2048 steps. The measured runs (seeds
                                  # 0-2) were resumed: seed 0 at 102,400, all at 184,320 and
                                  # 245,760; up to 245,760 they evaluated every 20,480 steps on 5
                                  # episodes and kept the best return (train: below, before
                                  # best_by existed)
SafeShield/DrawLetterShielded-v0: *hyperparams
env:
  env_id: SafeShield/DrawLetter-v0  # v0, not its base's v1: the shipped pretrained:ppo_M
                                    # was trained on it; kept, to reproduce that agent
  reward: {success_bonus: 1.0}    # ending at rest at the end point pays (same task)
  human_jitter:                   # a new placement at every reset (training and evaluation),
    offset_xy: 0.05               # m, as the experiments' seeds (configs/experiments/default.yaml)
    time_offset: 2.0              # s later in the clip at most
train:
  eval_freq: 10240                # env steps, all envs together: every 5 PPO updates
  eval_episodes: 10               # a different human placement each (reset seeds 1,000,000+)
  best_by: success                # best_model.zip: the most successful evaluation (then return)
  vec_env: dummy                  # both envs in one process (measured on a shared 2-core machine)
