site_name: sumo_platoon
site_description: A provably stable switched platoon controller driving Eclipse SUMO through work zones
docs_dir: docs
strict: true
# the generated tables are included into the pages (pymdownx.snippets), not pages of their own
exclude_docs: |
  generated/
validation:
  anchors: warn          # a link to a missing heading fails the strict build

theme:
  name: material
  font: false            # no web fonts: the site builds and reads offline
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
  palette:
    - scheme: default
      primary: teal

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Tutorial: tutorial.md
  - The run report and the figures: report.md
  - User guide:
      - Scenarios and the speed profile: scenarios.md
      - The controller's settings: controller.md
      - Detectors and the steady-state check: detectors.md
      - Real roads: real-roads.md
      - Automated vehicles in traffic: automation.md
      - Any SUMO scenario, sumo-gui, your own law: sumo-integration.md
      - The controller in your own simulation: plugin-guide.md
      - Delays, estimation and V2V: delay.md
      - Comparison with SUMO's models: comparison.md
      - Work-zone capacity at every market share: capacity.md
      - How close to a crash, safety and string stability: safety.md
      - The standard test battery: battery.md
      - Searching for the worst case: falsify.md
      - Sweeps and clusters: sweeps.md
      - Run folders you can trust: run-folders.md
      - Performance: performance.md
      - Design decisions: design-decisions.md
      - Verdicts: verdicts.md
  - Theory and validation:
      - What the paper claims, what holds in SUMO: theory.md
      - Delay compensation, derivation: theory/delay-compensation.md
  - Reference:
      - Scenario files: reference/scenario.md
      - Where keys act: reference/keys.md
      - Run folder: reference/run-folder.md
      - Commands: reference/cli.md
      - Python API: reference/api.md
  - Development:
      - Architecture: architecture.md
      - Where the numbers come from: numbers.md
      - The test suite: testing.md
      - Changelog: changelog.md

extra_css:
  - stylesheets/extra.css

hooks:
  - tools/mkdocs_hooks.py

markdown_extensions:
  - admonition
  - attr_list
  - footnotes
  - tables
  - toc:
      permalink: true
  - pymdownx.details
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.snippets:
      base_path: [!relative $config_dir]
      check_paths: true

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            members_order: source
            heading_level: 3
            show_signature_annotations: true
            filters: ["!^_"]
