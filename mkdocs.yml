site_name: liftedilc
site_description: Lifted-system (supervector) iterative learning control in Python
docs_dir: docs
strict: true
exclude_docs: |
  hooks/
  _tools/
  outputs/
hooks:
  - docs/hooks/tolerances.py
  - docs/hooks/mathml.py
  - docs/hooks/api.py

theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
  palette:
    - scheme: default
      primary: indigo

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - 'Tutorial: your own certified design': tutorial.md
  - 'Tutorial: from design to machine': tutorial-design-to-machine.md
  - Notation: notation.md
  - Architecture: architecture.md
  - Theory:
      - Lifting: theory/lifting.md
      - Causal Toeplitz operators: theory/toeplitz.md
      - Convergence and certificates: theory/convergence.md
      - Sampling zeros: theory/sampling-zeros.md
      - Composite ESO-ILC: theory/composite-eso-ilc.md
      - 'Robust Q-filtered ILC': theory/robust-ilc.md
      - 'Proven over the box': theory/parameter-boxes.md
      - 'Actuator limits (constrained ILC)': theory/constrained-ilc.md
      - What a certificate proves: theory/what-a-certificate-proves.md
      - 'Machines that do not reset': theory/no-reset.md
      - MIMO lifting: theory/mimo.md
      - MIMO laws and synthesis: theory/mimo-laws.md
      - 'Structured Q-filtered maps (no dense SVD)': theory/structured-maps.md
  - The paper, corrected: paper-corrections.md
  - AMB model: amb-model.md
  - 'Rigid rotor on two bearings': rotor.md
  - Tolerances and limits: tolerances.md
  - Performance: performance.md
  - Examples: examples.md
  - Command line: command-line.md
  - API reference: api.md

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.details
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_root_full_path: false
            members_order: source
            heading_level: 2
            filters: ["!^_"]
