# The composed config of `python -m parce_bench`. Its schema and every top-level default
# (task, seed, trials, torch_threads, data_workers, data_dir, data_labels, sweep_dir,
# navigation) are the dataclass parce_bench.run.RunConfig, stored as `run_config`; plugin
# groups (estimator, mapper, planner) get their nodes from the plugins' parameter
# dataclasses, and YAML files in those folders are presets only. Override anything on the
# command line, e.g.
#   python -m parce_bench estimator=knn estimator.k=10 profile=quick task=evaluate
defaults:
  - run_config
  - estimator: parce
  - mapper: parce
  - planner: trajectory_both
  - scenario: all
  - profile: default
  - override hydra/launcher: parce_joblib
  - _self_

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
