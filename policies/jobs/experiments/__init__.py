"""The experiments: the paper's reproduction ([`reproduce`][policies.jobs.experiments.reproduce]),
the one-episode demo (``policies.jobs.experiments.demo``) and their figures
(``policies.jobs.experiments.plots``)."""
