# @package _global_
# Restarts ranked by the physics (python train.py -m experiment=restarts [case=c2] [restarts.seeds=0,1,2,3,4,5]):
# the data-free preset from several seeds, and the sweep's selected.csv names the seed whose final network has the
# lowest training objective on the fixed held-out points (pipeline.holdout_loss; no reference, no deposit data in
# the choice). A seed can settle in a wrong solution (C4: a deposit creeping upslope, IoU 41-51 %) whose residual is
# higher; with these restarts the cost is their summed training time (selected.csv: restarts_train_time_s).
# Any preset works the same way: python train.py -m experiment=c4_cpu hydra.sweeper.params.seed=0,1,2,3
defaults:
  - data_free
  - _self_

restarts:
  seeds: "0,1,2,3"
# the sweep folder (conf/hydra/default.yaml reads it)
sweep_dir: multirun/restarts_${case.name}/${now:%Y-%m-%d_%H-%M-%S}
hydra:
  sweeper:
    params:
      seed: ${restarts.seeds}
