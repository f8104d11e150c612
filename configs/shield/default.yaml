# The shield's default: the paper's human model (Table I accelerations, 0.205 m / 0.08 m
# inflations; every value not given here is the paper's, see paper.yaml) protecting the whole
# body, i.e. both arms, the torso and the head: everything the env's contact monitor can touch.
# paper.yaml protects the tracked arm only, as the paper's experiment does.
model: body
