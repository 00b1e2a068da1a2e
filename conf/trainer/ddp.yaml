# Multi-GPU data parallel with Lightning's own DDP: `python train.py case=c4 trainer=ddp trainer.devices=4`.
# Each rank samples its own collocation points (seed + rank); gradients are averaged by DDP.
# On a SLURM cluster combine with hydra/launcher=submitit_slurm (docs/sweeps.md).
defaults:
  - default
  - _self_
accelerator: gpu
devices: auto
strategy: ddp
