site_name: truck-env
site_description: A fast, faithful Gymnasium environment for the truck-and-trailer backer-upper problem, with the cascaded fuzzy controller as its baseline
docs_dir: docs
site_dir: site
strict: true
exclude_docs: |
  hooks/
hooks:
  - docs/hooks/generated_pages.py
theme:
  name: material
  font: false  # the system fonts: the site fetches nothing from elsewhere
  features:
    - navigation.sections
    - content.code.copy
  palette:
    primary: indigo
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: ["."]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            heading_level: 2
            members_order: source
            merge_init_into_class: true
            show_signature_annotations: true
            separate_signature: true
validation:
  omitted_files: warn
  absolute_links: info
  unrecognized_links: warn
  anchors: warn
nav:
  - Home: index.md
  - User guide:
      - The environment: environment.md
      - Vector envs and other libraries: vector.md
      - Evaluation: evaluation.md
      - CI gating: ci.md
      - Training and baselines: training.md
      - Results: results.md
      - The fuzzy controllers: fuzzy.md
  - Project:
      - Performance: performance.md
      - Reliability: reliability.md
      - Architecture: architecture.md
      - Installing and developing: development.md
      - Changelog: changelog.md
  - Reference:
      - Python API: reference/api.md
      - Command line: reference/cli.md
