# The documentation site: mkdocs build --strict (tests/test_docs.py builds it
# into a temporary folder; `mkdocs serve` shows it at http://127.0.0.1:8000).
site_name: mobman_pin
site_description: Model-based robust control of wheeled mobile manipulators on Pinocchio
docs_dir: docs
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - navigation.indexes
    - content.code.copy
  palette:
    scheme: default
exclude_docs: |
  /gen_pages.py
  /includes.py
  /griffe_roles.py
  /reproduction/*.md
  /sweep/*.md
  /sweep_laws/*.md
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences:
      custom_fences:
        - name: mermaid
          class: mermaid
          format: !!python/name:pymdownx.superfences.fence_code_format
  - pymdownx.snippets:
      base_path: [docs]
      check_paths: true
plugins:
  - search
  - gen-files:
      scripts:
        - docs/gen_pages.py
  - literate-nav:
      nav_file: SUMMARY.md
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            extensions:
              - docs/griffe_roles.py:SphinxRoles
            docstring_style: google
            docstring_options:
              warn_unknown_params: false
              warn_missing_types: false
            show_source: false
            show_root_heading: false
            show_submodules: false
            members_order: source
            show_if_no_docstring: false
            heading_level: 2
            filters: ["!^_"]
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Guide:
      - The model and its checks: guide/model.md
      - The experiments: guide/experiments.md
      - Robustness sweeps: guide/sweeps.md
      - MuJoCo: guide/mujoco.md
      - Torque limits inside the controller: guide/torque-limits.md
      - Model-predictive control: guide/mpc.md
      - Control laws compared: guide/control-laws.md
      - Meshcat: guide/meshcat.md
      - Scenarios and the command line: guide/command-line.md
      - Performance and the compiled core: guide/performance.md
      - Faults and hostile files: guide/faults.md
      - Contributing: guide/contributing.md
  - Design: design.md
  - Reproduction:
      - Section 5 and beyond: reproduction.md
      - Robustness sweep: sweep.md
  - Reference: reference/
extra_css:
  - stylesheets/extra.css
