# @package _global_
# scale=paper: nothing changed -- the case file's paper setting (conf/case/c*.yaml, the paper's Table training_2d).
# Meant for a GPU or a cluster (docs/sweeps.md: hydra/launcher=slurm_gpu).
{}
