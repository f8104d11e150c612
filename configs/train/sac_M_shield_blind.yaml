# sac_M_shield.yaml with a policy blind to the human (env.observe_human false): the human is
# there, measured and read by the shield, but the observation's human slots are zeros. Only the
# shield keeps the robot off the person (see td3_M_shield_blind.yaml for why).
#   safeshield train --algo sac --config sac_M_shield_blind --seed S
# 100,000 steps: seeds 0-2 reached a success rate of 1.0 within them; the blind SAC learns in far
# fewer steps than the human-aware one (0.7 at 250,000).
base: sac_M_shield
SafeShield/DrawLetter-v0: {n_timesteps: 100000}
SafeShield/DrawLetterShielded-v0: {n_timesteps: 100000}
env:
  observe_human: false
