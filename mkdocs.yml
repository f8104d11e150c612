site_name: safeshield
site_description: Formally safe robot motion beside people - a Gymnasium env, an HSMM+MPC nominal policy and a verifying safety shield
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
extra_css:
  - stylesheets/extra.css
hooks:
  - docs/hooks.py
exclude_docs: |
  hooks.py
  examples/
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: ["."]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
            show_if_no_docstring: false
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Concepts: concepts.md
  - Environment: env.md
  - The shield: shield.md
  - Scenarios: scenarios.md
  - Finishing the work: availability.md
  - Nominal policy: policy.md
  - RL and benchmarks: rl.md
  - Shield your own env: own-env.md
  - Command line: cli.md
  - Results:
      - Paper experiment: results/default/index.md
      - Paper experiment, 10 placements: results/seeds/index.md
      - Benchmark (smoke): results/benchmark_smoke.md
      - Benchmark (main): results/benchmark_main.md
      - Availability beside people: results/benchmark_availability.md
  - API reference:
      - safeshield_env: api/env.md
      - Shield: api/shield.md
      - Human: api/human.md
      - Robot: api/robot.md
      - policies: api/policies.md
  - Changelog: changelog.md
