site_name: husky-gym
site_description: Gymnasium environments, gait pipeline, controllers and trained agents for the thruster-assisted Husky Carbon quadruped in MuJoCo
docs_dir: docs
site_dir: site
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - navigation.indexes
    - content.code.copy
    - search.highlight
  palette:
    primary: blue grey

exclude_docs: |
  hooks.py
  make_media.py
  data/

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

hooks:
  - docs/hooks.py

markdown_extensions:
  - admonition
  - attr_list
  - md_in_html
  - tables
  - toc:
      permalink: true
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
            docstring_style: google
            docstring_options:
              warn_missing_types: false
              warn_unknown_params: false
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            heading_level: 2
            members_order: source
            merge_init_into_class: true
            show_if_no_docstring: false
            filters: ["!^_"]
            show_signature_annotations: true
            separate_signature: true

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Robot model: robot.md
  - Environments:
      - environments/index.md
      - HuskyWalk-v1: environments/HuskyWalk-v1.md
      - HuskyNarrowPath-v1: environments/HuskyNarrowPath-v1.md
      - HuskyNarrowPathPush-v2: environments/HuskyNarrowPathPush-v2.md
      - HuskyLine-v0: environments/HuskyLine-v0.md
      - HuskyNarrowPathSpeed-v0: environments/HuskyNarrowPathSpeed-v0.md
      - HuskyLabTrot-v0: environments/HuskyLabTrot-v0.md
      - HuskyWalk-v0: environments/HuskyWalk-v0.md
      - HuskyNarrowPath-v0: environments/HuskyNarrowPath-v0.md
      - HuskyNarrowPathPush-v1: environments/HuskyNarrowPathPush-v1.md
      - HuskyNarrowPathPush-v0: environments/HuskyNarrowPathPush-v0.md
      - Vector environments: environments/vector.md
  - Controllers: controllers.md
  - The lab set-up: lab-setup.md
  - What is physically possible: physics-limits.md
  - Training and evaluation: training.md
  - Training beyond one machine: distributed.md
  - Results:
      - results/index.md
      - Tuning and design measurements: results/tuning.md
  - Performance: performance.md
  - Troubleshooting: troubleshooting.md
  - Architecture: architecture.md
  - API reference:
      - reference/index.md
      - Environments: reference/envs.md
      - Robot and simulation: reference/robot.md
      - Locomotion: reference/locomotion.md
      - Dynamics: reference/dynamics.md
      - Control: reference/control.md
      - Policies: reference/policies.md
      - Training: reference/training.md
      - Evaluation: reference/evaluation.md
