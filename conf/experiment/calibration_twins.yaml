# @package _global_
# Twin experiments of the fv calibration: observations made by the reference at known angles, calibrated back.
#   python calibrate.py -m experiment=calibration_twins
# One job per case (C2, C4); per job: 64 design solves shared by every trial, 20 true angle sets drawn from the
# prior (delta in [24, 32], phi in [20, 32] deg) solved once each with their +-0.5 deg neighbours (the Cramer-Rao
# bound at the truth), then
# 20 trials x {P1-P10, 40 points, full deposit map} x {0, 1, 3 mm} posteriors. <sweep>/twins.csv (one row per trial
# and parameter) and twins_summary.csv when the sweep ends; copy them with
#   python -m avalanche_pinn.calibration.report results/calibration --collect <sweep dir>
defaults:
  - override /case: c4

calibrate:
  bounds:                    # the prior, and the box the truths are drawn from (twins.draw_truths): equal, so
    delta_deg: [24.0, 32.0]  #   that a calibrated posterior's 90 % intervals cover 90 % of the truths
    phi_deg: [20.0, 32.0]
  n_design: 64
  refine: false              # one stage; the two-stage study: experiment=calibration_twins_sequential
  n_walkers: 24
  n_steps: 700
  n_burn: 200
  profile_points: 51
  twins:
    n_trials: 20
    first_trial: 0           # more trials later: n_trials=40 first_trial=20 runs trials 20-39 (0-19 unchanged)
    seed: 0
    data: [points10, points40, map]
    noise_mm: [0.0, 1.0, 3.0]
sweep_dir: multirun/calibration_twins/${now:%Y-%m-%d_%H-%M-%S}
hydra:
  sweeper:
    params:
      case: c2,c4
  callbacks:
    collect_twins:
      _target_: avalanche_pinn.calibration.twins.CollectTwins
