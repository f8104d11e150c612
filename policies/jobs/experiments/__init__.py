"""The experiments: the paper's reproduction (:mod:`~policies.experiments.reproduce`), the
one-episode demo (:mod:`~policies.experiments.demo`) and their figures
(:mod:`~policies.experiments.plots`)."""
