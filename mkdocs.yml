site_name: scara_smc
site_description: A 1996 DSP servo system as a graph of ROS 2 Jazzy nodes
docs_dir: docs
site_dir: site
strict: true
validation:
  nav:
    omitted_files: warn
    not_found: warn
  links:
    not_found: warn
    anchors: warn
    unrecognized_links: warn
theme:
  name: material
  font: false            # no fonts from the network: the site builds and reads offline
  features:
    - navigation.sections
    - content.code.copy
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - "Tutorial: your own control law": tutorial-law.md
  - Experiments and reports: experiments.md
  - Sweeps, robustness and Dask: sweeps.md
  - Real time: real-time.md
  - ROS 2 usage: ros2.md
  - Parameters reference: parameters.md
  - The model: model.md
  - Trust and failure: trust.md
  - Architecture: architecture.md
  - Contributing: contributing.md
  - Benchmarks: benchmarks.md
  - Design notes: design-notes.md
  - API: api.md
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: ["."]
          options:
            docstring_style: null
            show_source: false
            show_root_heading: false
            show_root_toc_entry: false
            members_order: source
            heading_level: 3
