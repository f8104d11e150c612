# td3_M_shield.yaml with a 10x velocity weight (reward.w_vel 5.0): a test of why off-policy
# agents fail on M: they reach the end point and then move at 0.02-0.28 m/s within
# 1-2 cm of it, never below the 0.01 m/s that success asks; with w_vel 0.5 a 0.1 m/s drift
# costs 8x less than 1 cm of position error. The task and its success test are unchanged.
#   safeshield train --algo td3 --config td3_M_shield_wvel --seed S
base: td3_M_shield
env:
  reward: {w_vel: 5.0}
