# The one-node Slurm of scripts/local_slurm.sh: CPU jobs of one core each, so that the
# machine's cores run that many jobs at once.
#   python -m trip_exp -m fusion=none modality=rgb,d profile=smoke hydra/launcher=local_slurm
defaults:
  - submitit_slurm
partition: local
gpus_per_node: null
tasks_per_node: 1
cpus_per_task: 1
mem_gb: 2
timeout_min: 60
max_num_timeout: 3   # a job that hits its time limit requeues itself up to 3 times, keeping its finished folds
additional_parameters:
  requeue: true      # requeued, not failed, when preempted or when its node dies
