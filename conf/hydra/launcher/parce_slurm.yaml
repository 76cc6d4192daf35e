# Slurm through submitit (pip install -e '.[cluster]'):
#   python -m parce_bench -m hydra/launcher=parce_slurm hydra.launcher.partition=<yours> \
#       estimator=parce,softmax,energy planner=baseline,trajectory_both
defaults:
  - submitit_slurm

# One job = one benchmark run; 2 CPU cores as on the reference machine.
timeout_min: 120
cpus_per_task: 2
mem_gb: 16
tasks_per_node: 1
nodes: 1
partition: null
submitit_folder: ${hydra.sweep.dir}/.submitit/%j
