# PPO-Lagrangian (policies/learners/ppo_lagrangian.py): configs/train/ppo.yaml's PPO, constrained
# on the episode cost `cost_key` (cost_intervention: steps on which the shield substituted the
# action; under --no-shield use cost, the contacts while moving) by a Lagrange multiplier that dual
# ascent raises while the mean episode cost is above cost_limit.
base: ppo
SafeShield/DrawLetter-v0: &lag
  cost_limit: 5.0          # substituted steps per episode (0.08 s of a 10 s v1 episode)
  lagrangian_lr: 0.05      # lambda step per rollout per unit of cost above the limit
  lagrangian_init: 0.0
  cost_key: cost_intervention
  cost_vf_lr: !!float 1e-3
  cost_vf_epochs: 10
SafeShield/DrawLetterShielded-v0: *lag
