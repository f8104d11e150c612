# td3_M_shield.yaml with the rest term (reward.w_rest 10 per m/s: once the reference is over,
# the commanded speed costs dt * 10 * |v|; configs/env RewardConfig): a test of why off-policy
# agents fail on M: they reach the end point and keep moving there. Unlike
# td3_M_shield_wvel.yaml it is zero during the letter. The task and its success test are unchanged.
#   safeshield train --algo td3 --config td3_M_shield_restterm --seed S
base: td3_M_shield
env:
  reward: {success_bonus: 1.0, w_rest: 10.0}
train:
  eval_episodes: 10
  best_by: success
