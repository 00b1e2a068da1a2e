# @package _global_
# Twin experiments of the two-stage fv calibration (what `python calibrate.py` runs by default): per trial the
# first stage's posterior on the shared 16-run design, then the trial's own second stage (its first estimate, the
# +-0.5 deg neighbours, 3 Sobol points in the box around the first posterior: 8 solves) and the posterior from the
# local emulator. The Cramer-Rao bound is the one the calibration reports: from the solves at the first estimate.
#   python calibrate.py -m experiment=calibration_twins_sequential
# C4, ten points and the full deposit map at 1 mm: 16 + 20 truths + 2 x 20 x 8 = 356 solves. <sweep>/twins_seq_c4.csv;
# copy with python -m avalanche_pinn.calibration.report results/calibration --collect <sweep dir>
defaults:
  - override /case: c4

calibrate:
  bounds:                    # the prior, and the box the truths are drawn from (twins.draw_truths): equal, so
    delta_deg: [24.0, 32.0]  #   that a calibrated posterior's 90 % intervals cover 90 % of the truths
    phi_deg: [20.0, 32.0]
  n_design: 16
  refine: true
  n_walkers: 24
  n_steps: 700
  n_burn: 200
  profile_points: 51
  twins:
    n_trials: 20
    seed: 0
    data: [points10, map]
    noise_mm: [1.0]
sweep_dir: multirun/calibration_twins_sequential/${now:%Y-%m-%d_%H-%M-%S}
hydra:
  sweeper:
    params:
      case: c4
  callbacks:
    collect_twins:
      _target_: avalanche_pinn.calibration.twins.CollectTwins
