# Point sets kept on the training device and resampled there.
n_collocation: 20000
n_ic: 3000
n_bc: 3000
# resample collocation points every this many steps (0: never, the paper's 1D setting samples once)
resample_every: 0
# collocation time distribution: uniform | beta (Beta(a, b) scaled to [0, t_max])
time_distribution: uniform
beta_a: 1.0
beta_b: 3.0
# 2D only: sparse deposit data file (x, y, t, h) or null; N points per profile for the minimum-data study
observations: null
obs_per_profile: null
