# The documentation site: `make docs` builds it into site/ (mkdocs build --strict).
# Generated at build time (mkdocs-gen-files, scripts in docgen/): the parameters page from the
# domain file, the measured pages from docs/measured/, the API reference from the package, the
# output formats page and JSON Schemas from the output models (hdca_mj/outputs/schemas.py).
site_name: hdca-mujoco
site_description: Hybrid dynamical cognitive agents (Aaron & Admoni 2010) on MuJoCo
docs_dir: docs
site_dir: site
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.indexes
    - navigation.top
    - content.code.copy
    - toc.follow

exclude_docs: |
  measured/pages/

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true

plugins:
  - search
  - gen-files:
      scripts:
        - docgen/gen_parameters.py
        - docgen/gen_measured.py
        - docgen/gen_api.py
        - docgen/gen_schemas.py
  - literate-nav:
      nav_file: SUMMARY.md
  - mkdocstrings:
      handlers:
        python:
          paths: ["."]
          options:
            docstring_style: google
            # The package's docstrings carry no types (the signatures have them) and document
            # related parameters in one entry ("x0, y0: ..."): not warnings about the API.
            docstring_options:
              warn_missing_types: false
              warn_unknown_params: false
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_submodules: false
            members_order: source
            filters: ["!^_"]
            show_if_no_docstring: true
            merge_init_into_class: true
            separate_signature: true
            show_signature_annotations: true
            heading_level: 1

nav:
  - Home: index.md
  - Guide:
      - guide/index.md
      - Worlds and domains as data: guide/worlds-and-domains.md
      - The clinic: guide/clinic.md
      - World events and interruptions: guide/events.md
      - Requests over time: guide/requests.md
      - Couriers together: guide/couriers.md
      - A team of couriers: guide/team.md
      - Sweeps and the atlas: guide/sweeps.md
      - Where the claims generalize: guide/scenarios.md
      - Reliability, bad input, resume, provenance: guide/reliability.md
      - The viewer: guide/viewer.md
      - Gymnasium: guide/gymnasium.md
      - PettingZoo: guide/pettingzoo.md
  - File formats:
      - Worlds: formats/worlds.md
      - Domains: formats/domains.md
      - Experiments and sweeps: formats/experiments.md
      - Outputs (run records, results, robust.json): formats/outputs.md
  - The model: model.md
  - Parameters: parameters.md
  - Assumptions: assumptions.md
  - Measured:
      - measured/index.md
      - Section 5 results: results/index.md
      - Over realizations (noise): results/robust.md
      - What carries each result: results/ablations.md
      - Geography: results/geography.md
      - Interruptions: results/interruptions.md
      - The clinic: results/clinic.md
      - A team of couriers: results/team.md
      - Sweeps and the atlas: results/atlas.md
      - Where the claims generalize: results/generalize.md
      - Speed: results/speed.md
  - API reference: reference/
  - Changelog: changelog.md
