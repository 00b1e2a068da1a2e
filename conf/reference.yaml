# Primary config of reference.py: the finite-volume reference for one case.
#   python reference.py case=c4 reference.dx=0.0025
#   python reference.py case=c2 reference=titan2d_like
defaults:
  - _self_
  - reference: default
  - case: c4
  - hydra: default
