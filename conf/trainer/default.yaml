# Training budget and Lightning Trainer settings. "epochs" = full-batch optimiser steps, as in the paper.
epochs: 20000
# L-BFGS steps after the Adam epochs, in the same run (0: Adam only, the paper's 1D setting)
lbfgs_steps: 0
# wall-clock limit, Lightning's DD:HH:MM:SS (null: none); a run stopped by it still evaluates and writes outputs
max_time: null
accelerator: auto
devices: 1
# Lightning strategy: auto | ddp (see trainer=ddp)
strategy: auto
precision: 32
# steps between validation against the exact/reference solution (logged as val/*)
val_every: 1000
# steps between checkpoints (last.ckpt is always written at the end)
ckpt_every: 1000
log_every: 50
progress_bar: true
# glibc (Linux): keep freed heap blocks for the next step instead of returning them to the OS (avalanche_pinn/
# allocator.py; the arithmetic is unchanged). Once set it holds for the rest of the process
keep_freed_memory: true
