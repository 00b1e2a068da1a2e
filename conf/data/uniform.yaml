# Point sets kept on the training device and resampled there.
n_collocation: 20000
n_ic: 3000
n_bc: 3000
# resample collocation points every this many steps (0: never, the paper's 1D setting samples once)
resample_every: 0
# collocation time distribution: uniform | beta (Beta(a, b) scaled to [0, t_max]) | mixed | log | log_mixed
time_distribution: uniform
log_time_scale: 0.01     # time_distribution=log: uniform in log(1 + t / log_time_scale)
beta_a: 1.0
beta_b: 3.0
# 2D only: sparse deposit data file (x, y, t, h) or null; N points per profile for the minimum-data study
observations: null
obs_per_profile: null
# 2D: where collocation points go: domain (the paper: uniform over the ~99 % dry domain) | envelope (a share
# envelope_fraction inside the reference's wetted space-time region dilated by envelope_margin_m, the rest uniform)
collocation_region: domain
envelope_fraction: 0.9
envelope_margin_m: 0.02
# 2D: share of IC points drawn in a box of +-2 R0 around the initial mass (0: uniform, the paper)
ic_focus_fraction: 0.0
# volume constraint quadrature (used when loss.w_volume > 0): times per resample, midpoint grid nx x ny
volume_times: 4
volume_grid: [48, 32]
# residual-based adaptive resampling (RAD, Wu et al. 2023): at each resample draw residual_pool candidates per point and
# keep n_collocation with probability r^residual_k / mean + residual_c (r: squared PDE residual); 0: off
residual_pool: 0
residual_k: 1.0
residual_c: 1.0
