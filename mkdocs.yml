# zerog's documentation site: `make docs` builds it (strict: a broken reference or link fails the build).
site_name: zerog
site_description: Space manipulators on orbit, on a gravity-offload suspension rig, and in 1 g.
docs_dir: docs
site_dir: site
strict: true
use_directory_urls: false

theme:
  name: material
  font: false            # no web fonts: the site opens offline
  features:
    - navigation.sections
    - content.code.copy

hooks:
  - tools/mkdocs_hooks.py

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
            show_signature_annotations: false
            separate_signature: true
            merge_init_into_class: true
            filters: ["!^_"]

markdown_extensions:
  - admonition
  - attr_list
  - md_in_html
  - tables
  - toc:
      permalink: true

extra_css:
  - zerog.css

not_in_nav: |
  /scenario.schema.json

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

nav:
  - Home: index.md
  - Tutorials:
      - The paper's experiment: tutorials/paper.md
      - Your own arm on your own rig: tutorials/own-arm-rig.md
      - A study that derives a requirement: tutorials/study.md
      - Analysing a ground-test log: tutorials/ground-test.md
  - Physics conventions: conventions.md
  - The rig's geometry: rig.md
  - Scenario and study keys: scenario-reference.md
  - Command line: cli.md
  - API reference:
      - zerog: api/zerog.md
      - zerog.simulate: api/simulate.md
      - zerog.dynamics: api/dynamics.md
      - zerog.fields: api/fields.md
      - zerog.kinematics: api/kinematics.md
      - zerog.trajectory: api/trajectory.md
      - zerog.arms: api/arms.md
      - zerog.rig: api/rig.md
      - zerog.scenario: api/scenario.md
      - zerog.job: api/job.md
      - zerog.compare: api/compare.md
      - zerog.checks: api/checks.md
      - zerog.crosscheck: api/crosscheck.md
      - zerog.export: api/export.md
      - zerog.study: api/study.md
      - zerog.study.results: api/study-results.md
      - zerog.groundtest: api/groundtest.md
      - zerog.tables: api/tables.md
      - zerog.errors: api/errors.md
