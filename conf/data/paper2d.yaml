# The paper's 2D sampling (Table training_2d): N_f = 50,000 with t ~ Beta(1, 3) on [0, t_max], x, y uniform;
# 5,000 IC points, 4,000 boundary points; collocation resampled every 500 epochs.
n_collocation: 50000
n_ic: 5000
n_bc: 4000
resample_every: 500
time_distribution: beta   # uniform | beta | mixed (half uniform, half Beta) | log (uniform in log(1 + t / log_time_scale)) | log_mixed (half uniform, half log)
log_time_scale: 0.01     # s (time_distribution=log)
beta_a: 1.0
beta_b: 3.0
# sparse deposit data: a CSV (x, y, t, h in SI) or null for the case's points sampled from the reference
observations: null
# minimum-data study: N points per profile (centreline + cross-slope, final deposit); null: the case's points
obs_per_profile: null
# 2D: where collocation points go: domain (the paper: uniform over the ~99 % dry domain) | envelope (a share
# envelope_fraction inside the reference's wetted space-time region dilated by envelope_margin_m, the rest uniform)
# | kinematic (the same share inside a front-speed bound from the scene's parameters: no solution needed, see
# avalanche_pinn.data.envelope) | labels (model.frame=lagrangian: the initial mass's labels, models/flow_map.py)
collocation_region: domain
envelope_fraction: 0.9
envelope_margin_m: 0.02
# 2D: share of IC points drawn in a box of +-2 R0 around the initial mass (0: uniform, the paper)
ic_focus_fraction: 0.0
# volume constraint quadrature (used when loss.w_volume > 0): times per resample, midpoint grid nx x ny
volume_times: 4
volume_grid: [48, 32]
# residual-based adaptive resampling (RAD, Wu et al. 2023): at each resample draw residual_pool candidates per point and
# keep n_collocation with probability r^residual_k / mean + residual_c (r: squared PDE residual, weighted as the loss
# weights it: loss.mass_power); 0: off
residual_pool: 0
residual_k: 1.0
residual_c: 1.0
