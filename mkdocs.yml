site_name: coupling-explorer
site_description: Dynamic coupling between the controlled and uncontrolled directions of underactuated robots, and how it predicts gait robustness.
docs_dir: docs
strict: true
use_directory_urls: false  # the built site also works opened from disk (file://)

theme:
  name: material
  font: false  # no web fonts fetched from a CDN
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
  palette:
    - scheme: default

exclude_docs: |
  /*.py
  __pycache__/
  *.sqlite

hooks:
  - docs/hooks.py

extra_css:
  - assets/katex/katex.min.css
  - stylesheets/extra.css
  - stylesheets/print.css

markdown_extensions:
  - admonition
  - attr_list
  - def_list
  - tables
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.details

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: sphinx
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
            show_if_no_docstring: false
            heading_level: 2

nav:
  - Home: index.md
  - Conventions: conventions.md
  - Methods: methods.md
  - Walkthrough:
      - Overview: walkthrough.md
      - Two-link biped: walkthrough/two_link.md
      - Acrobot: walkthrough/acrobot.md
      - Three-link biped: walkthrough/three_link.md
      - Five-link biped: walkthrough/five_link.md
      - Five-link, passive knees: walkthrough/five_link_passive_knees.md
  - Tutorials:
      - Start the explorer: tutorials/explorer.md
      - Derive, export, call from C: tutorials/export_c.md
      - Optimise and simulate a gait: tutorials/optimise.md
      - Analyse robustness: tutorials/robustness.md
      - A grid on a Dask cluster: tutorials/dask_grid.md
      - Add a new model: tutorials/new_model.md
  - Examples:
      - Overview: examples.md
      - 00 Derive the two-link biped: examples/00_derive_two_link.md
      - 01 Coupling along a step: examples/01_coupling_along_a_step.md
      - 02 Passive walking: examples/02_passive_walking.md
      - 03 Optimise a gait: examples/03_optimise_a_gait.md
      - 04 Closed-loop walk: examples/04_closed_loop_walk.md
      - 05 Rough terrain: examples/05_rough_terrain.md
      - 06 Export C: examples/06_export_c.md
      - 07 Stability of the limit cycle: examples/07_limit_cycle_stability.md
  - Results:
      - Feasibility of the speeds: feasibility.md
      - Reproduction: reproduction.md
      - Coupling and robustness over the feasible grid: correlation.md
      - "Robustness of the three-link and five-link bipeds": models-robustness.md
      - Speed: performance.md
      - "The full report: section IV at 0.40 m/s": reproduction/full/report.md
      - The quick report: reproduction/report.md
  - API reference:
      - derivations: api/derivations.md
      - explorer: api/explorer.md
