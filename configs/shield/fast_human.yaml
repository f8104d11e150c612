# For humans faster than the default preset's 2 m/s (the DeepMimic punch's wrist reaches
# 5 m/s): the whole body and every robot link as in default.yaml, but only the paper's
# acceleration model (Table I; no speed bound), which the punch as the env plays it respects
# (wrist 177 of 189 m/s^2). Larger sets than default.yaml's, so more interventions.
# Every key not given here is paper.yaml's / the dataclass default.
model: body
robot_reach: links
human_models: [acceleration]
