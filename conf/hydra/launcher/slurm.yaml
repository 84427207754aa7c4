# Slurm through submitit (pip install -e ".[slurm]"), sized by what each run uses (src/blinddex/slurm.py):
#   python -m blinddex.train -m hydra/launcher=slurm [hydra.launcher.partition=P] task=football variant=... seed=0-4
#   python -m blinddex.sweep sweeps/football.yaml hydra/launcher=slurm    # every stage at once, by dependencies
# Before submitting, the request is checked against the partition's nodes (sinfo) and refused in one line if no
# node can hold it. Before its time limit a job gets SIGUSR2, checkpoints at the end of its iteration and is
# requeued by submitit; the requeued job resumes from that checkpoint (train.log says so).
_target_: hydra_plugins.blinddex_launcher.slurm_launcher.BlindDexSlurmLauncher
partition: null          # your cluster's partition (null: the cluster's default)
gpus_per_node: ${blinddex_gpus:${device}}        # 1 for device=cuda, else 0 (a CPU run holds no GPU)
cpus_per_task: ${blinddex_cpus:${env.nthread}}   # the MuJoCo threads: set env.nthread=N to ask for N CPUs (0 -> 16);
                         # in the job, env.nthread=0 and train.torch_threads=0 use exactly the CPUs it was given
mem_gb: ${blinddex_mem_gb:${env.num_envs},${eval.episodes},${eval.max_envs}}  # measured footprint x 1.5 at
                         # the larger of env.num_envs and the evaluation's envs (blinddex.slurm.memory_gb)
tasks_per_node: 1
nodes: 1
timeout_min: 1440        # 24 h per job; it requeues and resumes after
name: ${hydra.job.name}
stderr_to_stdout: false
qos: null
comment: null
constraint: null
exclude: null
gres: null
cpus_per_gpu: null
gpus_per_task: null
mem_per_gpu: null
mem_per_cpu: null
account: null
signal_delay_s: 120      # the signal comes this long before the time limit: checkpoint, exit, requeue
max_num_timeout: 20      # requeues allowed after time-outs / preemptions
additional_parameters: {}
array_parallelism: 20    # at most this many jobs of an array run at once
setup: null              # shell lines run in the job before the training (module load ..., source .venv/...)
submitit_folder: ${hydra.sweep.dir}/.submitit/%j   # the jobs' own stdout / stderr: <runs_root>/.submitit/<job id>/
wait: true               # wait for the jobs, reporting their states (false: submit, print the job ids, return)
poll_s: 30               # seconds between state reports while waiting
check_partition: true    # compare the request with the partition's nodes (sinfo) before submitting
