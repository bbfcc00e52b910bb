site_name: flexjoint
site_description: Robust position-only motion control of uncertain flexible-joint manipulators with the EID method
docs_dir: docs
site_dir: build/site
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
  palette:
    primary: indigo
nav:
  - Home: index.md
  - Guides:
      - The method and the model: method.md
      - The command line: cli.md
      - The Python API: python.md
      - Controllers compared: comparison.md
      - Monte Carlo studies: montecarlo.md
      - Analysis and tuning: tuning.md
      - The digital controller: digital.md
      - Estimation on coarse encoders: estimation.md
      - Deploying to a C rig: deploy.md
      - Identifying the model from a log: identification.md
      - The integrator: integrator.md
      - Multi-link arms: multilink.md
      - Performance: performance.md
      - Architecture: architecture.md
      - Development: development.md
  - API reference:
      - api/index.md
      - Scenarios: api/scenario.md
      - Plant model: api/model.md
      - Design: api/design.md
      - Controllers: api/control.md
      - Simulation: api/sim.md
      - Analysis: api/analysis.md
      - Figures and reports: api/report.md
      - C export: api/export.md
hooks:
  - tools/docs_hooks.py
validation:
  nav:
    omitted_files: warn
    not_found: warn
  links:
    not_found: warn
    absolute_links: warn
    unrecognized_links: warn
    anchors: warn
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            filters: ["!^_"]
            heading_level: 2
            extensions:
              - tools/griffe_roles.py:SphinxRoles
exclude_docs: |
  figures/**/*.csv
  figures/**/*.json
  figures/**/*.md
  figures/**/*.html
  figures/**/*.toml
