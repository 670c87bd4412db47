# The docs site: `mkdocs build --strict` (CI builds it in tests/run_all.sh; a broken link
# fails the build). Pages are docs/*.md; docs/hooks.py copies the files under training/
# into the site and includes the envs' docstrings (see docs/index.md, "About these pages").
site_name: DeltaHands gym
site_description: Vectorised RL environments for soft Delta-robot hands, Rust core
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
hooks:
  - docs/hooks.py
exclude_docs: |
  hooks.py
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
  - pymdownx.superfences
# MkDocs' default validation: a link to a missing file is a warning, which --strict makes
# an error; links to folders (training/results/cube_reposition/) stay allowed.
nav:
  - Home: index.md
  - Hands and kinematics: hands.md
  - Physics model: physics.md
  - Environments:
      - Using the envs: environments.md
      - Cube repositioning: cube.md
      - Cap twisting: cap.md
      - Cloth folding: cloth.md
      - Adding a task: adding-a-task.md
  - Learning:
      - Training: training.md
      - Demonstration datasets: datasets.md
      - Benchmarking action spaces: benchmarking.md
      - Using other libraries: other-libraries.md
  - Grasp evaluation: grasp.md
  - Export to other simulators: export.md
  - Performance: performance.md
  - History: history.md
