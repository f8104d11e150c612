"""The jobs: what runs agents, none of it imported by an agent (``tests/project/test_layout.py``).

- ``policies.jobs.cli``: the ``safeshield`` command (also ``python -m policies``);
- ``policies.jobs.rl``: ``safeshield train`` / ``evaluate`` / ``sweep`` of the RL learners;
- ``policies.jobs.experiments``: ``safeshield reproduce`` (the paper's experiment) and
  ``safeshield demo``, their figures and videos;
- ``policies.jobs.benchmark``: ``safeshield benchmark --suite`` (the learner comparison
  suites of ``configs/benchmark``; the speed scripts are the repository's ``benchmarks/``);
- ``policies.jobs.parallel``: the Ray runner of reproduce, benchmark and sweep.

This package imports nothing heavy, so ``safeshield --help`` starts without torch.
"""
