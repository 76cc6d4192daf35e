# The default sweep launcher: local processes, one job per core.
defaults:
  - joblib

n_jobs: -1
