site_name: parce_bench
site_description: A benchmark library for competency-aware robot navigation
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy

# docs/scripts/ holds the scripts that draw docs/images and generate docs/results; they are
# not pages.
exclude_docs: |
  scripts/
  results/runs/

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.details

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          options:
            docstring_style: google
            # "a, b: ..." documents two parameters at once in a few docstrings.
            docstring_options:
              warn_unknown_params: false
              warn_missing_types: false
            show_source: false
            show_root_heading: true
            show_submodules: false
            members_order: source
            filters: ["!^_"]
            merge_init_into_class: true

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Simulator:
      - Simulator: simulator.md
      - The lunar world: world.md
      - Objects: objects.md
  - Estimators and metrics:
      - Estimators and metrics: estimators.md
      - Regional baselines: regional_baselines.md
  - Navigation: navigation.md
  - Configuration: configuration.md
  - Plugins: plugins.md
  - Results format: results-format.md
  - Troubleshooting: troubleshooting.md
  - Reliability: reliability.md
  - Design: design.md
  - API reference: api.md
  - Results:
      - Results: results/index.md
      - The main job: results/main_job.md
      - Overall estimators: results/overall_estimators.md
      - Regional mappers: results/regional_mappers.md
      - Planners: results/planners.md
      - Mapper navigation: results/mapper_navigation.md
      - Held-out trials: results/heldout_trials.md
      - Image size: results/image_size.md
  - Experiments:
      - Experiments: experiments/index.md
      - The main job on the previous world: experiments/previous_world.md
      - Competency estimators: experiments/estimators.md
      - "Navigation: headline tables": experiments/navigation_tables.md
      - Navigation experiments: experiments/navigation.md
      - Architecture: experiments/architecture.md
      - Chaos test: experiments/chaos.md
      - Determinism: experiments/determinism.md
      - Timings: experiments/timings.md
      - World render time: experiments/world_render_time.md
      - Regional baselines' cost: experiments/regional_baselines_cost.md
      - Performance: experiments/performance.md
      - A first run: experiments/first_run.md
      - Classifier confusion: experiments/classifier_confusion.md
      - Ray launcher: experiments/ray_launcher.md
