# Ray (pip install -e '.[cluster]'); connects to a running cluster with
#   python -m parce_bench -m hydra/launcher=parce_ray hydra.launcher.ray.init.address=auto ...
# or starts a local one when address is null.
defaults:
  - ray

ray:
  init:
    address: null
  remote:
    num_cpus: 2
