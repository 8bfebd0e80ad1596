site_name: suspension-drops
site_description: Suspension drops settling beside a vertical wall in Stokes flow, and which integrator to trust at what cost
docs_dir: docs
site_dir: site
strict: true
# docs/figures links to results/: the pages show the studies' figures where they discuss them, and the site
# copies the pictures only, never the stores
exclude_docs: |
  figures/**
  !figures/**/*.png
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
extra_css:
  - stylesheets/extra.css
markdown_extensions:
  - tables
  - toc:
      permalink: true
nav:
  - Home: index.md
  - Studies:
      - The paper comparison: paper.md
      - Which setting reproduces the statistics: work_precision.md
      - Which model a scene needs: model_ladder.md
      - Toward the experiments' particle count: large_n.md
      - Finite size: finite_size.md
  - The model:
      - Model: model.md
      - Integrators: integrators.md
      - Break-up detection: detector.md
  - Benchmark your own method: plugins.md
  - Performance: performance.md
  - Command line:
      - Guide: cli.md
      - Reference: cli_reference.md
  - Results index: results.md
  - Development: development.md
