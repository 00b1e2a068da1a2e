# Primary config of calibrate.py: back-analysis of the friction angles from an observed final deposit.
#   python calibrate.py case=c4 data.observations=deposit.csv calibrate.params=[delta_deg,phi_deg]
#   python calibrate.py case=c4                       # synthetic: P1-P10 from the reference at the case's angles
#   python calibrate.py -m experiment=calibration_twins   # the twin study (C2, C4; results/calibration/)
# data.observations: a points CSV (x,y,t,h; t = case.t_max), a footprint (mask .npy on the reference grid, or a
# polygon CSV x,y), a deposit map (.npz with h (nx, ny)), or a list of them. See docs/calibration.md.
# The training groups are listed only because case files set the paper's training defaults in them.
defaults:
  - _self_
  - reference: default
  - data: uniform
  - loss: default
  - optim: adam
  - trainer: default
  - case: c4
  - calibrate: default
  - experiment: null
  - hydra: default
