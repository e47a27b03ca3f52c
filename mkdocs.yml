site_name: mpctrack
site_description: UAV ground-target tracking research toolbox (Theodorakopoulos 2009, reproduced and extended)
repo_url: ""
docs_dir: docs
strict: true
theme:
  name: material
  features: [navigation.sections, content.code.copy]
markdown_extensions:
  - tables
  - admonition
  - toc: {permalink: true}
  - pymdownx.highlight
  - pymdownx.superfences
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          options:
            docstring_style: null
            show_source: false
            show_root_heading: true
            heading_level: 3
            members_order: source
nav:
  - Home: index.md
  - Tutorial: tutorial.md
  - How-to guides:
      - Add a cost term: howto/cost-term.md
      - Write a formulation: howto/formulation.md
      - Run a sweep on Dask: howto/dask.md
      - Ship planners as a package: howto/plugin-package.md
  - Reference:
      - Python API: api.md
      - Formulation keys: formulation.md
      - Thesis equations in the code: thesis-map.md
      - Conventions and metrics: conventions.md
  - Explanation:
      - Architecture: architecture.md
      - What reproduces: explanation/reproduction.md
      - How it is tested: explanation/testing.md
