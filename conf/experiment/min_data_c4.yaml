# @package _global_
# Section 5.3: minimum-data study on C4 -- N = 1..20 observation points per profile (2N in total: centreline y = 0
# and cross-slope x = 0 of the final deposit), 3 seeds each.
#   python train.py -m experiment=min_data_c4                  # scale=smoke: N = 1, 5 x 2 seeds, tiny budget
#   python train.py -m experiment=min_data_c4 scale=paper      # N = 1..20 x 3 seeds = 60 jobs (GPU / cluster)
# summary.csv + figures/rmse_vs_N.png in the sweep folder (multirun/min_data_c4_<scale>/<time>).
defaults:
  - override /case: c4

scale: smoke            # smoke | paper
data:
  obs_per_profile: 5    # the paper's choice (10 points); swept below
min_data:
  sweep:
    paper: {n: "range(1,21)", seeds: "0,1,2"}
    smoke: {n: "1,5", seeds: "0,1"}
# the sweep folder (conf/hydra/default.yaml reads it)
sweep_dir: multirun/min_data_c4_${scale}/${now:%Y-%m-%d_%H-%M-%S}
hydra:
  sweeper:
    params:
      +experiment/scale/min_data_c4: ${scale}
      data.obs_per_profile: ${min_data.sweep.${scale}.n}
      seed: ${min_data.sweep.${scale}.seeds}
