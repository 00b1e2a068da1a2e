# @package _global_
# Appendix A: hyperparameter sensitivity of the 1D PINN, one hyperparameter at a time around the paper's setting.
#   python train.py -m experiment=hp_sensitivity_1d                 # scale=smoke: 16 tiny jobs, ~1 min on 2 CPU cores
#   python train.py -m experiment=hp_sensitivity_1d scale=paper     # 3 cases x 5 axes x 5 values x 3 seeds = 225 jobs
# Each job takes one axis (a file of conf/experiment/hp_1d/: lr, width, depth, n_collocation, epochs) and one entry
# (hp.level) of that axis's value list (hp.levels.<scale>.<axis>). Every other key keeps the case's paper setting
# (conf/case/sh1d_*.yaml) at scale=paper, or the tiny budget of conf/experiment/scale/hp_sensitivity_1d/smoke.yaml.
# Jobs record study.axis / study.value; summary.csv and figures/sensitivity_<case>.png group them across seeds.
# Do not also fix an axis key on the command line (e.g. model.width=32): a command-line override beats the axis.
scale: smoke            # smoke | paper
hp:
  level: "0"          # index into each axis list, a string (it is part of an interpolated key)
  levels:
    # five values per axis; each list holds every case's paper value (width 8/32/64, 2000/10000/20000 collocation
    # points, 5000/10000/20000 epochs, lr 1e-3, depth 5)
    paper:
      lr: [1.0e-4, 3.0e-4, 1.0e-3, 1.0e-2, 1.0e-1]
      width: [8, 16, 32, 64, 128]
      depth: [2, 3, 5, 7, 9]
      n_collocation: [1000, 2000, 5000, 10000, 20000]
      epochs: [1000, 2000, 5000, 10000, 20000]
    smoke:
      lr: [1.0e-3, 1.0e-2]
      width: [8, 16]
      depth: [2, 3]
      n_collocation: [128, 256]
      epochs: [30, 60]
  values: ${.levels.${scale}}
  # the size of the sweep per scale (Hydra sweep syntax)
  sweep:
    paper: {cases: "sh1d_decoupled_h,sh1d_decoupled_u,sh1d_coupled", axes: "lr,width,depth,n_collocation,epochs", levels: "'0','1','2','3','4'", seeds: "0,1,2"}
    smoke: {cases: "sh1d_decoupled_h,sh1d_coupled", axes: "lr,width", levels: "'0','1'", seeds: "0,1"}
# the sweep folder (conf/hydra/default.yaml reads it)
sweep_dir: multirun/hp_sensitivity_1d_${scale}/${now:%Y-%m-%d_%H-%M-%S}
hydra:
  sweeper:
    params:
      +experiment/scale/hp_sensitivity_1d: ${scale}
      case: ${hp.sweep.${scale}.cases}
      +experiment/hp_1d: ${hp.sweep.${scale}.axes}
      hp.level: ${hp.sweep.${scale}.levels}
      seed: ${hp.sweep.${scale}.seeds}
