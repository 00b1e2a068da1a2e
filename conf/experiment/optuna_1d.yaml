# @package _global_
# Hyperparameter search beyond grids: Optuna (TPE) minimises `objective` (a key of metrics.json) on the coupled 1D
# case over learning rate, width and depth.
#   python train.py -m experiment=optuna_1d                    # scale=smoke: 3 trials of a tiny budget
#   python train.py -m experiment=optuna_1d scale=paper        # 40 trials at the paper's budget
# Results: multirun/optuna_1d_<scale>/<time>/optimization_results.yaml (best params) and summary.csv (every trial).
# A failed trial must return NaN (Optuna marks it FAIL and goes on); see docs/sweeps.md.
defaults:
  - override /case: sh1d_coupled
  - override /hydra/sweeper: optuna
  - override /hydra/sweeper/sampler: tpe

scale: smoke            # smoke | paper
objective: rmse_h_mean  # the metrics.json key train.py returns to the sweeper
optuna:
  trials: {paper: 40, smoke: 3}
# the sweep folder (conf/hydra/default.yaml reads it)
sweep_dir: multirun/optuna_1d_${scale}/${now:%Y-%m-%d_%H-%M-%S}
hydra:
  sweeper:
    direction: minimize
    study_name: optuna_1d_${scale}
    storage: null
    n_trials: ${optuna.trials.${scale}}
    n_jobs: 1
    max_failure_rate: 0.25
    sampler:
      seed: 0
    params:
      +experiment/scale/optuna_1d: ${scale}
      optim.lr: tag(log, interval(1.0e-4, 1.0e-1))
      model.width: choice(16, 32, 64)
      model.depth: range(2, 6)
