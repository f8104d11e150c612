"""The experiments: the paper's reproduction (:mod:`~policies.jobs.experiments.reproduce`), the
one-episode demo (:mod:`~policies.jobs.experiments.demo`) and their figures
(:mod:`~policies.jobs.experiments.plots`)."""
