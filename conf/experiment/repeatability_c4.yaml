# @package _global_
# Appendix E: repeatability of C4 -- the same setting from 3 random seeds.
#   python train.py -m experiment=repeatability_c4              # scale=smoke: 2 seeds, tiny budget
#   python train.py -m experiment=repeatability_c4 scale=paper  # 3 seeds at the paper's setting (GPU / cluster)
# summary.csv, figures/seed_spread.png (RMSE, IoU, time per seed) and figures/profiles_across_seeds.png
# (centreline / cross-slope profiles of every run, reference dashed) in multirun/repeatability_c4_<scale>/<time>.
defaults:
  - override /case: c4

scale: smoke            # smoke | paper
repeatability:
  seeds: {paper: "0,1,2", smoke: "0,1"}
# the sweep folder (conf/hydra/default.yaml reads it)
sweep_dir: multirun/repeatability_c4_${scale}/${now:%Y-%m-%d_%H-%M-%S}
hydra:
  sweeper:
    params:
      +experiment/scale/repeatability_c4: ${scale}
      seed: ${repeatability.seeds.${scale}}
