site_name: kfjax
site_description: Differentiable inertial-navigation calibration in JAX
docs_dir: docs
strict: true
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
theme:
  name: material
  features:
    - navigation.sections
    - navigation.indexes
    - content.code.copy
# the build's own scripts are not pages
exclude_docs: |
  /hooks.py
  /griffe_rst.py
hooks:
  - docs/hooks.py
plugins:
  - search
  - mkdocs-jupyter:
      include: ["*.ipynb"]
      execute: false
      include_source: false
      cache: false
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            # kfjax's docstrings are Markdown (**Arguments:** lists, code spans), not Google or
            # NumPy sections: render them as they are
            docstring_style: null
            extensions:
              - docs/griffe_rst.py:SphinxRolesToCode
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_submodules: true
            show_if_no_docstring: true
            members_order: source
            heading_level: 2
            show_signature_annotations: false
            separate_signature: true
            filters: ["!^_"]
markdown_extensions:
  - admonition
  - attr_list
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.details
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.inlinehilite
  - pymdownx.arithmatex:
      generic: true
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Concepts:
      - Conventions: concepts/conventions.md
      - The loss F: concepts/loss.md
      - The paper and the choices made: concepts/paper.md
      - Sensor errors and rotation schemes: concepts/sensor-errors.md
      - Systematic calibration: concepts/systematic-calibration.md
      - Schemes designed by gradient: concepts/scheme-design.md
  - Guides:
      - Simulated data: guides/simulate.md
      - Data files, import, export, inspect: guides/data.md
      - Shipped data sets: guides/datasets.md
      - Allan variance and IMU noise: guides/allan.md
      - Calibration: guides/calibration.md
      - Minimising F: guides/optimisers.md
      - Sweeps and Monte-Carlo: guides/sweeps.md
      - Executions and scale-out: guides/distributed.md
      - Moving vehicles and field tests: guides/field.md
      - Compilation and speed: guides/performance.md
  - Validation: validation.md
  - Benchmarks: benchmarks.md
  - Paper reproduction: reproduction.md
  - Notebooks:
      - notebooks/01_pipeline.ipynb
      - notebooks/02_table3.ipynb
      - notebooks/03_autodiff_vs_fd.ipynb
      - notebooks/04_allan.ipynb
      - notebooks/05_real_data.ipynb
      - notebooks/06_sweeps.ipynb
      - notebooks/07_field_tests.ipynb
      - notebooks/08_beyond_biases.ipynb
  - Reference:
      - Command line: reference/cli.md
      - API:
          - reference/api/index.md
          - kfjax.core: reference/api/core.md
          - kfjax.io: reference/api/io.md
          - kfjax.sim: reference/api/sim.md
          - kfjax.noise: reference/api/noise.md
          - kfjax.nav: reference/api/nav.md
          - kfjax.filter: reference/api/filter.md
          - kfjax.objective: reference/api/objective.md
          - kfjax.optimise: reference/api/optimise.md
          - kfjax.studies: reference/api/studies.md
          - kfjax.datasets: reference/api/datasets.md
