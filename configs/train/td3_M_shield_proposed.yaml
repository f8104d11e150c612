# td3_M_shield.yaml learning from its proposed action (the shield is part of the dynamics), for
# the comparison of what the shield does to learning (against td3_M_shield.yaml, which stores
# the executed action):
#   safeshield train --algo td3 --config td3_M_shield_proposed --seed S
base: td3_M_shield
shield:
  store_executed_action: false
