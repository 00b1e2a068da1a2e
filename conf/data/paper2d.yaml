# The paper's 2D sampling (Table training_2d): N_f = 50,000 with t ~ Beta(1, 3) on [0, t_max], x, y uniform;
# 5,000 IC points, 4,000 boundary points; collocation resampled every 500 epochs.
n_collocation: 50000
n_ic: 5000
n_bc: 4000
resample_every: 500
time_distribution: beta
beta_a: 1.0
beta_b: 3.0
# sparse deposit data: a CSV (x, y, t, h in SI) or null for the case's points sampled from the reference
observations: null
# minimum-data study: N points per profile (centreline + cross-slope, final deposit); null: the case's points
obs_per_profile: null
