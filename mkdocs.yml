site_name: shearjam
site_description: >-
  Molecular dynamics and scaling analysis of sheared frictionless granular matter near the
  jamming transition (Otsuki & Hayakawa, Prog. Theor. Phys. 121, 647 (2009)).
docs_dir: docs
site_dir: site
strict: true
use_directory_urls: true
# every broken link, including a link to a missing heading, is a warning (an error in strict)
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

# Helpers that build pages from the code at build time (CLI reference, API index, validation
# table); they are not pages themselves.
hooks:
  - docs/hooks/shearjam_docs.py
exclude_docs: |
  hooks/
  run_tutorial.py

theme:
  name: material
  # the system's fonts: the site loads nothing from the network (no Google Fonts)
  font: false
  features:
    - navigation.sections
    - navigation.top
    - toc.follow
    - content.code.copy
  palette:
    - scheme: default
      toggle:
        icon: material/brightness-7
        name: dark mode
    - scheme: slate
      toggle:
        icon: material/brightness-4
        name: light mode

nav:
  - Home: index.md
  - Installation: install.md
  - Model specification: model.md
  - Command line reference: cli.md
  - Tutorial: tutorial.ipynb
  - Campaigns and clusters:
      - Campaigns and stores: campaigns.md
      - Running on a cluster: cluster.md
      - The GPU (cuda) backend: cuda.md
      - Rate ramps (hysteresis): ramp.md
      - Jamming points without shear: jamming.md
  - Python API reference:
      - Overview (package shearjam): api/index.md
      - shearjam.config: api/config.md
      - shearjam.errors: api/errors.md
      - shearjam.md.engine: api/engine.md
      - shearjam.md.backend: api/backend.md
      - shearjam.md.result: api/result.md
      - shearjam.md.start_state: api/start_state.md
      - shearjam.units: api/units.md
      - shearjam.campaign.spec: api/spec.md
      - shearjam.campaign.store: api/store.md
      - shearjam.campaign.sweep: api/sweep.md
      - shearjam.campaign.tables: api/tables.md
      - shearjam.campaign.jam: api/jam.md
      - shearjam.md.jamming: api/md_jamming.md
      - shearjam.ramp: api/ramp.md
      - shearjam.analysis.theory: api/theory.md
      - shearjam.analysis.collapse: api/collapse.md
      - shearjam.analysis.fits: api/fits.md
      - shearjam.analysis.plots: api/plots.md
      - shearjam.analysis.report: api/report.md
      - shearjam.analysis.jamming: api/jamming.md
      - shearjam.analysis.budget: api/budget.md
      - shearjam.analysis.branches: api/branches.md
      - shearjam.analysis.claims: api/claims.md
      - shearjam.crosscheck.lammps: api/crosscheck.md
  - Cross-check with LAMMPS: crosscheck.md
  - Validation:
      - The validation campaign: validation.md
      - Validation notes (dated log): validation-notes.md
      - Validation report: report/report.md
  - How to cite: citing.md

markdown_extensions:
  - admonition
  - attr_list
  - def_list
  - footnotes
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.details
  - pymdownx.highlight
  - pymdownx.inlinehilite
  - pymdownx.superfences

# MathJax 3 from the site itself (copied in by the hook from the docs extra's
# django-static-mathjax): the equations render offline, from the files too
extra_javascript:
  - javascripts/mathjax.js
  - javascripts/mathjax/tex-svg.js

plugins:
  - search
  - mkdocs-jupyter:
      include: ["*.ipynb"]
      ignore: ["*.md", "*.py"]
      # the outputs are stored in the notebook by docs/run_tutorial.py (its full size) and
      # checked against its code by tests/test_tutorial.py
      execute: false
      include_source: true
      cache: false
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            # The docstrings are plain text, with Google-style "Parameters:" sections in places
            # (parsed as such). The griffe extension below reads the "#:" comments above
            # constants as their docstrings and shows plain "name: text" parameter lines as
            # lists (the sources are not changed).
            extensions:
              - docs/hooks/griffe_shearjam.py:ShearjamDocstrings
            docstring_style: google
            docstring_options:
              ignore_init_summary: true
              warn_unknown_params: false
              warn_missing_types: false
            docstring_section_style: table
            show_root_heading: true
            show_root_full_path: true
            show_source: false
            show_signature_annotations: true
            separate_signature: true
            signature_crossrefs: true
            merge_init_into_class: true
            # the public API first: the extension gives each module an __all__ (above),
            # in which order the members follow, classes and functions before constants
            members_order: [__all__, source]
            group_by_category: false
            filters: ["!^_"]
            show_if_no_docstring: true
            heading_level: 2
