site_name: synth
site_description: Verified full-state-feedback gains for series elastic actuators
repo_name: synth
docs_dir: docs
site_dir: site
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - 'Tutorial: datasheet to firmware': tutorial.md
  - Concepts: concepts.md
  - Hardware readiness: readiness.md
  - Commands:
      - Overview: commands/index.md
      - verify: commands/verify.md
      - optimize: commands/optimize.md
      - sweep: commands/sweep.md
      - export: commands/export.md
      - schedule: commands/schedule.md
      - robot: commands/robot.md
      - plot: commands/plot.md
      - contact: commands/contact.md
      - simulate: commands/simulate.md
      - identify, bench, new: commands/identify.md
  - Coming from MATLAB: matlab.md
  - The mathematics: theory.md
  - Reliability: reliability.md
  - Architecture: architecture.md
  - Benchmarks: benchmarks.md
  - Gallery: gallery.md
  - API reference: api.md

# Internal links and anchors are checked; with strict: true every warning fails the build.
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

hooks:
  - docs/_hooks/gallery.py

exclude_docs: |
  _hooks/
  samples/

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.details
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.inlinehilite
  - pymdownx.snippets:
      base_path: [.]
      check_paths: true

extra_javascript:
  - javascripts/mathjax.js
  - https://unpkg.com/mathjax@3/es5/tex-mml-chtml.js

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
            show_signature_annotations: true
            separate_signature: true
            members_order: source
            filters: ["!^_"]
