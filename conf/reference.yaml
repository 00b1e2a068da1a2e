# Primary config of reference.py: the finite-volume reference for one case.
#   python reference.py case=c4 reference.dx=0.0025
#   python reference.py case=c2 reference=titan2d_like
# The training groups are listed only because case files set the paper's training defaults in them;
# reference.py reads case.* and reference.* alone.
defaults:
  - _self_
  - reference: default
  - data: uniform
  - loss: default
  - optim: adam
  - trainer: default
  - case: c4
  - hydra: default
