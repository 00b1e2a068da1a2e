# calibrate.* -- the fv engine: space-filling design of reference solves, GP emulator, emcee posterior.
engine: fv                 # fv | pinn (planned)
params: [delta_deg, phi_deg]
bounds:                    # uniform prior (degrees); the design fills this box
  delta_deg: [23.0, 33.0]
  phi_deg: [18.0, 34.0]
noise_mm: 1.0              # Gaussian noise sigma of observed depths (mm)
footprint_sigma_m: 0.005   # sigma of footprint lengths (m); its area's sigma is this times the perimeter
area_sigma_m2: 0.002       # sigma of a wetted-area observation (m^2)
design: sobol              # sobol | lhs (scipy.stats.qmc, scrambled, seeded)
n_design: 32               # solver runs of the design
workers: 2                 # processes solving the design
seed: 0
n_walkers: 32              # emcee
n_steps: 1500
n_burn: 500
profile_points: 81         # grid per parameter for the misfit profiles (and the walkers' start)
fd_step_deg: 0.5           # finite-difference step of the Cramer-Rao sensitivities (solver runs at the estimate)
crb: true
max_components: 12         # principal components of each observed quantity emulated by a GP
sensitivity_n: 256         # SALib Sobol base sample on the emulator
identifiable_max_fraction: 0.6   # a 90 % interval wider than this share of the bounds: not identifiable
observed_area_m2: null     # a final wetted area (m^2, h > H0/50) to fit, e.g. a published run's
twins: null                # set by experiment=calibration_twins
