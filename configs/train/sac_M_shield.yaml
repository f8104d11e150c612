# SAC on SafeShield/DrawLetterShielded-v0, letter M, the default scenario (the co-worker of
# configs/env/default.yaml, placement jittered at every reset) under the default shield:
#   safeshield train --algo sac --config sac_M_shield --seed S
# The hyperparameters of sac_M_nohuman.yaml, which is the same run without human and shield;
# the replay buffer stores the executed action (shield: below).
# Differs from sac.yaml where the measurements on this 2-core machine asked for it: a smaller
# net and batch (steps per second), few uniform-random warm-up steps (they fling the arm to the
# workspace bounds), a small initial entropy coefficient (the dt-scaled tracking reward is
# ~1e-3 per step: SAC's default alpha 1.0 would drown it for ~10k steps) and a success bonus
# (the task is the same; see configs/env RewardConfig.success_bonus).
#
# Hyperparameters in rl-baselines3-zoo's format, keyed by env id: this file is also rl_zoo3's
# --conf-file (see configs/train/ppo.yaml); the env:, shield:, train: sections are safeshield's.
base: sac
SafeShield/DrawLetter-v0: &hyperparams
  n_timesteps: 250000             # the measured seed 0 was resumed at 50,000, 75,000, 100,000 and
                                  # 200,000; until 200,000 it evaluated on 5 episodes and kept
                                  # the best return (train: below, before best_by existed)
  buffer_size: 100000             # the whole run: nothing is forgotten
  learning_starts: 1000
  batch_size: 128
  ent_coef: auto_0.001
  policy_kwargs: "dict(net_arch=[128, 128])"
SafeShield/DrawLetterShielded-v0: *hyperparams
env:
  env_id: SafeShield/DrawLetter-v0  # v0, not its base's v1: the shipped pretrained:sac_M (sac_M_shield_blind)
                                    # was trained on it; kept, to reproduce that agent
  reward: {success_bonus: 1.0}
  human_jitter:                   # a new placement at every reset (training and evaluation),
    offset_xy: 0.05               # m, as the experiments' seeds (configs/experiments/default.yaml)
    time_offset: 2.0              # s later in the clip at most
shield:
  # true: store the action the shield executed in the replay buffer. Learning from the proposed
  # action, SAC stalled here (seed 0: 200 interventions an episode, success 0 at 20,000 steps):
  # a replaced step teaches the critic an outcome its action did not cause.
  store_executed_action: true
train:
  eval_freq: 5000
  eval_episodes: 10               # a different human placement each (reset seeds 1,000,000+)
  best_by: success                # best_model.zip: the most successful evaluation (then return)
  checkpoint_freq: 10000
