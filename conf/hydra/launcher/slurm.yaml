# Slurm through submitit (pip install -e ".[slurm]"):
#   python -m blinddex.train -m hydra/launcher=slurm hydra.launcher.partition=gpu task=football variant=... seed=0-4
# Every job is one run directory. Before its time limit a job gets submitit's signal (SIGUSR2), checkpoints at
# the end of its iteration and is requeued by submitit; the requeued job resumes from that checkpoint.
defaults:
  - submitit_slurm

partition: null          # your cluster's partition (null: the cluster's default)
gpus_per_node: 1
tasks_per_node: 1
cpus_per_task: 16        # MuJoCo's thread pool (env.nthread=0 uses them all)
mem_gb: 64
timeout_min: 1440        # 24 h per job
array_parallelism: 20    # at most this many jobs of the array run at once
signal_delay_s: 120      # the signal comes this long before the time limit: checkpoint, exit, requeue
max_num_timeout: 20      # requeues allowed after time-outs / preemptions
submitit_folder: ${hydra.sweep.dir}/.submitit/%j
