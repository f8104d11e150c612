# td3_M_shield.yaml with a reward penalty of 0.01 on every step the shield substituted (about
# twice the tracking term's per-step cost at the 2.6 cm error of a good episode), for the
# comparison of what the shield does to learning (against td3_M_shield.yaml, no penalty):
#   safeshield train --algo td3 --config td3_M_shield_penalty --seed S
base: td3_M_shield
shield:
  intervention_penalty: 0.01
