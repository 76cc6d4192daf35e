# The composed config of `python -m parce_bench`. Plugin groups (estimator, mapper, planner)
# get their nodes from the plugins' parameter dataclasses; YAML files in those folders are
# presets only. Override anything on the command line, e.g.
#   python -m parce_bench estimator=knn estimator.k=10 profile=quick task=evaluate
defaults:
  - estimator: parce
  - mapper: parce
  - planner: trajectory_both
  - scenario: all
  - profile: default
  - override hydra/launcher: parce_joblib
  - _self_

# list | data | train | evaluate | navigate | report | pipeline
task: pipeline
seed: 0
# Navigation trials per scenario; null = the profile's `trials`.
trials: null
# torch intra-op threads (written beside every timing); null = 2 for a single run (the
# reference machine has 2 cores), 1 per job in a -m sweep (one job per core).
torch_threads: null
# task=navigate (parce_bench.navigation.NavigationConfig): oracle = competency from the
# simulator's exact unfamiliar-pixel mask; threshold_share calibrates non-probabilistic scores;
# overall_share / regional_share calibrate that score even when it is probabilistic (an
# operating point as a false-alarm rate, to carry between trainings); first_trial shifts the
# trials' seeds (seed + first_trial onwards) for a held-out check.
navigation:
  oracle: false
  threshold_share: 0.95
  overall_share: null
  regional_share: null
  fit_dynamics: true
  fit_steps: 1500
  fit_scenario: astro1
  resume: true
  first_trial: 0
  gif: true
  gif_frames: 40
  plots: true
# Your own images instead of the simulator's (ImageFolder layout: ID/<class>/*, OOD/*,
# optional OOD_masks/*; see parce_bench/datasets.py); null = render them in the simulator.
data_dir: null
# Image labels: simulator (exact ground-truth classes) | clusters (features → PCA → k-means).
data_labels: simulator
# For task=report: the multirun folder to aggregate.
sweep_dir: null

hydra:
  job:
    chdir: false
    config:
      override_dirname:
        exclude_keys: [hydra.sweep.dir]
  sweep:
    # One folder per combination, named by its overrides (over 200 bytes: cut, ended by a hash
    # of the whole list), so rerunning a killed sweep with the same hydra.sweep.dir finds and
    # skips the jobs that completed.
    dir: multirun/${now:%Y-%m-%d}/${now:%H-%M-%S}
    subdir: ${parce_job_dir:${hydra.job.override_dirname}}
