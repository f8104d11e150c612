# td3_M_shield.yaml with a policy blind to the human (env.observe_human false): the human is
# there, measured and read by the shield, but the observation's human slots are zeros, as in
# td3_M_nohuman. Only the shield keeps the robot off the person; the agent learns the letter
# and to recover from the shield's stops (it sees shield_active). Why (as measured):
# beside the jittered co-worker the human-aware TD3 reads 0.2 / 0.4 / 0.2 at 50,000 steps,
# without a human it reads 1.0, and the co-worker never touched the unshielded robot in
# training: the 18 human slots slow off-policy learning here more than they help it.
#   safeshield train --algo td3 --config td3_M_shield_blind --seed S
base: td3_M_shield
env:
  observe_human: false
train:
  eval_episodes: 10               # a different human placement each (reset seeds 1,000,000+)
  best_by: success                # best_model.zip: the most successful evaluation (then return)
