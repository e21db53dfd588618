# The documentation site: `make docs` (mkdocs build --strict into site/); tests/test_docs.py builds it
# on every test run. A new page goes into nav below.
site_name: flightstack
site_description: INDI-SMC/SMDO quadrotor flight stack and Bebop 2 software-in-the-loop simulator
docs_dir: docs
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.suggest
  palette:
    primary: indigo
plugins:
  - search
  - mkdocs-jupyter:
      execute: false            # the tests execute the notebooks; the site shows their stored outputs
      include: ["tutorials/*.ipynb"]
      include_source: true
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: ["."]
          load_external_modules: false
          options:
            preload_modules: [sitl, tools, flightstack]
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_signature_annotations: true
            separate_signature: true
            members_order: source
            filters: ["!^_"]
            show_if_no_docstring: false
            merge_init_into_class: true
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
validation:
  links:
    not_found: warn
    absolute_links: warn
    unrecognized_links: warn
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - User guide:
      - Flying from the command line: guide/command-line.md
      - Flying from Python: guide/python.md
      - The flight-test mirror: guide/flight-test-mirror.md
      - Ground stations: guide/ground-stations.md
      - Security: guide/security.md
      - Analysis (fsa): guide/analysis.md
      - Campaigns and the gains search: guide/campaigns.md
      - Parameters and their files: guide/parameters.md
      - The controller's tunable values: guide/controller-values.md
      - Airframes: guide/airframes.md
      - Shipped airframes, the physics plant, identification: airframes.md
      - PX4 simulator API: px4_api.md
      - Interactive reports: reports.md
      - Reliability: reliability.md
      - The downward sonar: sonar.md
      - Modelling choices: guide/modelling.md
  - Tutorials:
      - The Sec. 4 fault case: tutorials/sec4_fault_case.ipynb
      - Tuning K_s for a case: tutorials/tune_ks.ipynb
      - A small campaign and its envelope: tutorials/campaign_envelope.ipynb
      - Analysing a tlog: tutorials/analyse_tlog.ipynb
  - Results:
      - Sec. 4, measured: results/sec4.md
      - The ablation: results/ablation.md
      - Sec. 5 flight tests: results/sec5.md
      - The sampling rate and Sec. 5, measured: sampling_rate.md
      - Speed: results/speed.md
  - Architecture: architecture.md
  - API reference:
      - flightlab: api/flightlab.md
      - flightlab.kernels: api/kernels.md
  - Development: development.md
