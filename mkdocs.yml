# The documentation site: the model specification, the guides (their python blocks are
# executed by tests/test_docs.py) and the API reference generated from the docstrings and
# the typed stubs (python/tillvib/_core.pyi) by mkdocstrings. Why this tool:
# docs/reference/about.md. Build: `mkdocs build --strict` (run by .ci/run).
site_name: tillvib
site_description: Vertical oscillations and depth deviation of towed tillage and seeding implements
docs_dir: docs
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.indexes
    - content.code.copy
    - search.highlight

# A page under docs/ that is not listed below is still built (and searchable), with an
# INFO line, not a warning: so a branch that adds a page does not break the strict build
# of another. tests/test_api_reference.py asks for each page to be listed here.
validation:
  nav:
    omitted_files: info
  links:
    not_found: warn
    anchors: warn

exclude_docs: |
  *.py

nav:
  - Home: index.md
  - Model specification: model.md
  - Guides:
      - The paper layer: paper.md
      - The mechanism model: mechanism.md
      - Field profiles: profiles.md
      - Simulation: engine.md
      - Monte-Carlo campaigns: montecarlo.md
      - Design studies: design-study.md
      - "Study: surface, tractor and soil": field-sources-study.md
      - Releasing: release.md
  - API reference:
      - reference/index.md
      - Implement and the linear model: reference/implement.md
      - Fields: reference/field.md
      - Simulation: reference/simulate.md
      - Monte-Carlo: reference/montecarlo.md
      - Design studies: reference/design.md
      - The paper layer: reference/paper.md
      - Errors and warnings: reference/errors.md
      - About this reference: reference/about.md

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences

plugins:
  - search
  - autorefs
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [python]
          options:
            # the Rust extension's classes are read from python/tillvib/_core.pyi,
            # statically: the site builds without the compiled module
            allow_inspection: false
            extensions:
              - tools/griffe_sphinx_roles.py:SphinxRoles
            docstring_style: sphinx
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_symbol_type_heading: true
            show_symbol_type_toc: true
            show_signature_annotations: true
            separate_signature: true
            signature_crossrefs: true
            members_order: source
            inherited_members: true
            merge_init_into_class: true
            show_if_no_docstring: false
            filters: ["!^_"]
            heading_level: 2
