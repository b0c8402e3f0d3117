# granwave's documentation site: `make docs` (mkdocs build --strict) writes it to site/.
# Why MkDocs + Material + mkdocstrings: docs/about-the-docs.md.
site_name: granwave
site_description: Highly nonlinear solitary waves in granular chains and their interaction with linear elastic media
repo_name: granwave
docs_dir: docs
site_dir: site
strict: true

exclude_docs: |
  _hooks/
  benchmarks/
  snippets/

hooks:
  - docs/_hooks/granwave_docs.py

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - navigation.footer
    - content.code.copy
    - search.highlight
  palette:
    - scheme: default
      toggle: {icon: material/weather-night, name: dark mode}
    - scheme: slate
      toggle: {icon: material/weather-sunny, name: light mode}

extra_css:
  - stylesheets/extra.css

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

plugins:
  - search
  - autorefs
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: numpy
            extensions:
              - docs/_hooks/sphinx_roles.py:SphinxRoles
            show_source: false
            show_signature_annotations: true
            separate_signature: true
            signature_crossrefs: true
            members_order: source
            merge_init_into_class: true
            show_if_no_docstring: false
            filters: ["!^_"]
            heading_level: 2
  - mkdocs-jupyter:
      include: ["tutorials/*.py"]
      execute: true
      allow_errors: false
      cache: false
      include_source: true
      ignore_h1_titles: false

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - User guide:
      - The model and its conventions: model.md
      - Media: media.md
      - Sensors: sensors.md
      - Contact laws: contact-laws.md
      - Numerics and accuracy: numerics.md
      - Sweeps: sweeps.md
      - Measured data and fitting: inverse.md
      - Choosing the set-up (design): design.md
      - Scan maps and monitoring series: scans.md
  - Tutorials:
      - tutorials/index.md
      - 1. A chain on steel and on PTFE: tutorials/t1_walls.py
      - 2. A rod and a composite: tutorials/t2_rod_composite.py
      - 3. A sweep with a plot: tutorials/t3_sweep.py
      - 4. Measured strikes, analysed and fitted: tutorials/t4_measured.py
      - 5. A monitoring series, curing: tutorials/t5_curing.py
  - Validation against the paper: validation.md
  - Performance: performance.md
  - Architecture: architecture.md
  - Reference:
      - Command line: reference/cli.md
      - API reference: reference/api/index.md
  - About these docs: about-the-docs.md
