site_name: twolip
site_description: Few-shot imitation learning by programmatic feature induction (TwoLIP) on grid games
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  font: false          # no web fonts: the site builds and reads offline
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.suggest
  palette:
    - scheme: default
      primary: teal
hooks:
  - docs/hooks/mount.py
exclude_docs: |
  hooks/
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.details
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            show_source: false
            docstring_style: sphinx
            members_order: source
            show_root_heading: true
            heading_level: 2
            filters: ["!^_"]
validation:
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - User guide:
      - How it works: concepts.md
      - The games:
          - games/index.md
          - TwoPileNim: games/TwoPileNim.md
          - CheckmateTactic: games/CheckmateTactic.md
          - StopTheFall: games/StopTheFall.md
          - ReachForTheStar: games/ReachForTheStar.md
          - Chase: games/Chase.md
          - ReachTheCorner: games/ReachTheCorner.md
      - Your own task: your-own-task.md
      - The command line: cli.md
      - Using an LLM: llm.md
      - Shortcut checks: shortcuts.md
      - Sweeps and Dask: sweeps.md
  - Results:
      - Results: results.md
      - Tasks nobody tuned for: generality.md
      - Benchmarks: benchmarks.md
      - Studies:
          - Per task: studies/per_task.md
          - Paper tasks against the records: studies/paper_vs_before.md
          - The same on ten seeds: studies/paper_vs_before10.md
          - Breaking tree ties: studies/tree_ties.md
          - Counts along a line: studies/line_counts.md
          - The same at 10 demonstrations: studies/line_counts10.md
          - One strategy at 10 demonstrations: studies/many10.md
          - Families in every strategy at 10: studies/many_families10.md
          - Pruning re-induced clauses: studies/clause_pruning.md
          - Off-grid tests at the start: studies/start_anchors.md
          - Counts of side neighbours: studies/neighbour_counts.md
          - Leave one task out: studies/loto_regimes.md
  - Reference:
      - Python API: reference/api.md
      - Games API: reference/games.md
      - Learning: reference/learning.md
      - CLI reference: cli-reference.md
      - LLM prompts:
          - TwoPileNim: prompts/TwoPileNim.md
          - CheckmateTactic: prompts/CheckmateTactic.md
          - StopTheFall: prompts/StopTheFall.md
          - ReachForTheStar: prompts/ReachForTheStar.md
          - Chase: prompts/Chase.md
          - ReachTheCorner: prompts/ReachTheCorner.md
  - FAQ: faq.md
  - Development: development.md
  - Changelog: changelog.md
