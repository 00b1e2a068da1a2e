# Primary config of train.py. Groups are composed in this order; a case file (@package _global_) may set the
# paper's per-scene defaults for model/data/trainer, and an experiment preset overrides a few keys on top.
# A plain `python train.py` (no overrides but hydra.*) runs experiment=sh1d_fast (train.py adds it and says so:
# minutes on a CPU); `python train.py case=sh1d_coupled` is the paper's 20,000-epoch run.
defaults:
  - _self_
  - model: eulerian
  - physics: default
  - data: uniform
  - loss: default
  - optim: adam
  - trainer: default
  - logger: tensorboard
  - reference: default
  - case: sh1d_coupled
  - experiment: null
  - hydra: default

seed: 0
# Resume: a path to a Lightning checkpoint, or "last" for <run dir>/checkpoints/last.ckpt
ckpt_path: null
# A fresh run refuses a hydra.run.dir that already holds a run's results or checkpoints; true replaces them
overwrite: false
# Initialise the network's weights from another run's checkpoint (transfer learning)
init_from: null
# Evaluation grid (1D: nx x nt over the whole domain and window; 2D: the reference's grid and snapshot times)
evaluation:
  nx: 401
  nt: 81
  profile_times: [0.0, 0.5, 1.0, 2.0, 3.0, 4.0]
  figures: true

