# Slurm through submitit, one GPU per job (the paper profile). Edit or override the partition:
#   python -m trip_exp +sweep=table1 profile=paper hydra/launcher=cluster hydra.launcher.partition=gpu
defaults:
  - submitit_slurm
partition: null
gpus_per_node: 1
tasks_per_node: 1
cpus_per_task: 8
mem_gb: 64
timeout_min: 720
max_num_timeout: 3   # a job that hits its time limit requeues itself up to 3 times, keeping its finished folds
additional_parameters:
  requeue: true      # requeued, not failed, when preempted or when its node dies
