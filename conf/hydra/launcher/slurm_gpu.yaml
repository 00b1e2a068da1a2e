# Slurm through hydra-submitit-launcher, one GPU per job: `python train.py -m experiment=... scale=paper
# hydra/launcher=slurm_gpu hydra.launcher.partition=<partition> [hydra.launcher.account=<account>]`.
# Every key of the plugin's submitit_slurm config can be overridden (hydra.launcher.timeout_min=..., qos, constraint,
# additional_parameters={...}). Job logs and pickles land in <sweep dir>/.submitit/<job id>/.
defaults:
  - submitit_slurm

partition: null          # your cluster's GPU partition (sinfo -s)
account: null
timeout_min: 720         # per job; a job stopped by Slurm resumes with ckpt_path=last and the same run dir
gpus_per_node: 1
tasks_per_node: 1
cpus_per_task: 8
mem_gb: 32
nodes: 1
array_parallelism: 64    # at most this many jobs of the sweep run at once
setup:                   # shell lines run in the sbatch script before the job (e.g. activate the venv)
  - export OMP_NUM_THREADS=${hydra.launcher.cpus_per_task}
