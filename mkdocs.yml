site_name: jaxshade
site_description: Differentiable object-space polygon shadows and bump mapping, after two 1978 papers
docs_dir: docs
site_dir: site
strict: true
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.details

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: sphinx
            show_source: false
            show_root_heading: true
            show_root_full_path: false
            show_signature_annotations: true
            separate_signature: true
            merge_init_into_class: true
            members_order: source
            heading_level: 2

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Concepts:
      - Scenes: scenes.md
      - Shadows and topology: topology.md
      - Topology events: events.md
      - Rendering: rendering.md
      - Bump maps: bump-maps.md
      - Area lights: area-lights.md
      - Fitting lights: fitting-lights.md
      - Fitting bump tables: fitting-bump-tables.md
      - Fitting geometry: fitting-geometry.md
      - Global search and verdicts: search-and-verdicts.md
      - Sun studies: sun-study.md
      - Shading for EnergyPlus: energyplus.md
      - Performance: performance.md
  - Contracts:
      - Scene format: scene-format.md
      - Image model: image-model.md
      - Conventions: conventions.md
      - Command line: cli.md
      - Result formats: formats.md
      - Image files: images.md
  - Results: results.md
  - How the code is organised: code-organisation.md
  - API reference:
      - Scenes: api/scene.md
      - Topology: api/topology.md
      - Rendering: api/rendering.md
      - Fitting: api/fitting.md
      - Reference path: api/reference.md
      - Sun studies: api/sun.md
      - Errors and files: api/errors.md
