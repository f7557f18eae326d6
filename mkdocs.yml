site_name: hule_viz
site_description: Subsystem-based adaptive impedance control of a 7-DoF haptic exoskeleton, made visible
docs_dir: docs
site_dir: build/site
strict: true
validation:
  links:
    not_found: warn
    anchors: warn
    unrecognized_links: warn

theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy

markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences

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
            members_order: source
            filters: ["!^_"]

nav:
  - Home: index.md
  - Your own controller: controllers.md
  - Theory: theory.md
  - The device: device.md
  - A real device (port): device_port.md
  - Judged against the paper: judged.md
  - Z-width: zwidth.md
  - VDC: vdc.md
  - Baselines: baselines.md
  - Table I: table1.md
  - The page: page.md
  - A classroom: classroom.md
  - Lessons: lessons.md
  - Recordings: recording.md
  - Performance: performance.md
  - API reference: reference.md
