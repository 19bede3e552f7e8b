site_name: jaxctrl
site_description: JAX-native, differentiable, vectorised simulator and gain tuner for robot manipulator control
repo_url: https://github.com/jaxctrl/jaxctrl
strict: true
theme:
  name: material
  features: [navigation.sections, content.code.copy]
nav:
  - Home: index.md
  - Command line: cli.md
  - Performance: performance.md
  - Readings of the thesis: thesis-readings.md
  - The thesis re-run (full):
      - Claims and verdicts: reproduction/claims.md
      - Report (every table and figure): reproduction/report.md
  - API reference:
      - Simulation: api/simulate.md
      - Plants: api/plants.md
      - Scenarios and references: api/scenarios.md
      - Controllers: api/controllers.md
      - Metrics and statistics: api/metrics.md
      - Tuning: api/tune.md
      - Gain scheduling and networks: api/schedule.md
      - Thesis reproduction: api/thesis.md
      - Tables, digital loops, processes: api/tabular.md
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            show_submodules: false
            members_order: source
            filters: ["!^_"]
            heading_level: 2
markdown_extensions:
  - admonition
  - pymdownx.highlight
  - pymdownx.superfences
