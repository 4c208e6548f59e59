# The documentation site: `pip install -e ".[docs]" && mkdocs build --strict` (or `mkdocs serve`).
# Built from docs/ without network access: no web fonts, no analytics, no plugin that fetches.
site_name: templatedesign
site_description: Template-based optimal design of underactuated robots
docs_dir: docs
site_dir: site
strict: true
use_directory_urls: false
theme:
  name: material
  font: false
  features:
    - navigation.sections
    - content.code.copy
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Guide: guide.md
  - Models: models.md
  - Data: data.md
  - Reproduce: reproduce.md
  - Performance: performance.md
  - Architecture: architecture.md
  - Notebooks:
      - The SDAB design end to end: notebooks/sdab.ipynb
      - Your own robot: notebooks/own_robot.ipynb
  - API:
      - Reference (public names): api.md
      - Modules: reference.md
  - More:
      - Design and contracts: design.md
      - Assumptions: assumptions.md
      - Mechanism: mechanism.md
      - Changelog: CHANGELOG.md
markdown_extensions:
  - toc:
      permalink: true
  - admonition
  - tables
  - pymdownx.superfences
plugins:
  - search
  - mkdocs-jupyter:
      execute: false
      include_source: true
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
            filters: ["!^_"]
hooks:
  - docs/hooks.py
exclude_docs: |
  *.py
validation:
  links:
    anchors: warn
