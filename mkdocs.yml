site_name: railspectrum
site_description: The loads a working rail-road excavator puts on the rails, over its whole working space.
docs_dir: docs
exclude_docs: |
  hooks.py
site_dir: site
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
  font: false            # no fonts fetched at build or view time: the site works offline
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            heading_level: 2
            members_order: source
            show_signature_annotations: true
            separate_signature: true
hooks:
  - docs/hooks.py
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
nav:
  - Getting started: index.md
  - In brief: overview.md
  - The machine file: machine-file.md
  - The built-in machine: default-machine.md
  - Outputs of run: outputs.md
  - Interfaces: interfaces.md
  - Choosing tools: tools.md
  - Load cases: load-cases.md
  - The track: track.md
  - Studies: study.md
  - Calibration: calibration.md
  - Size limits: limits.md
  - Replaying a log: replay.md
  - The model: model.md
  - Architecture: architecture.md
  - Development: development.md
  - API reference:
      - Machines and points: api/machine.md
      - Sweeps: api/sweep.md
      - Charts: api/chart.md
      - Check and symmetry: api/check.md
