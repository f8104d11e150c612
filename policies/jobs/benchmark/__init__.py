"""``safeshield benchmark --suite NAME``: declared suites of tasks x baselines x shield settings x
seeds, trained with one budget per learner, evaluated on the scenario's test pool (held-out
placements, tracked arm and clip of the shipped recordings, not other people: docs/scenarios.md),
aggregated across seeds with IQM and 95% stratified-bootstrap intervals.

Modules: ``policies.jobs.benchmark.suite`` (the suite YAML and its cells),
``policies.jobs.benchmark.cells`` (one cell: train if a learner, then evaluate),
``policies.jobs.benchmark.stats`` (IQM, bootstrap, performance profiles),
``policies.jobs.benchmark.report`` (tables, JSON, plots, the results page),
``policies.jobs.benchmark.run`` (the whole suite: resume, progress, Ray).
"""
