# calibrate.* -- the fv engine: space-filling design of reference solves, GP emulator, emcee posterior, then a
# second stage of solves around that posterior and a local emulator there; the pinn engine: calibrate.pinn below.
engine: fv                 # fv | pinn
params: [delta_deg, phi_deg]
bounds:                    # uniform prior (degrees); the design fills this box
  delta_deg: [23.0, 33.0]
  phi_deg: [18.0, 34.0]
noise_mm: 1.0              # Gaussian noise sigma of observed depths (mm)
footprint_sigma_m: 0.005   # sigma of footprint lengths (m); its area's sigma is this times the perimeter
area_sigma_m2: 0.002       # sigma of a wetted-area observation (m^2)
design: sobol              # sobol | lhs (scipy.stats.qmc, scrambled, seeded)
n_design: 16               # solver runs of the first stage's design (over the bounds)
workers: 2                 # processes solving the design
seed: 0
n_walkers: 32              # emcee
n_steps: 1500
n_burn: 500
profile_points: 81         # grid per parameter for the misfit profiles (and the walkers' start)
fd_step_deg: 0.5           # finite-difference step of the Cramer-Rao sensitivities (solver runs at the estimate)
crb: true
max_components: 12         # principal components of each observed quantity emulated by a GP
emulator_param_scale: true # the emulator's variance times the angles' leave-one-out mean square z (>= 1)
sensitivity_n: 256         # SALib Sobol base sample on the emulator
identifiable_max_fraction: 0.6   # a 90 % interval wider than this share of the bounds: not identifiable
refine: auto               # second stage: the first estimate, its +-fd_step neighbours and refine_points more solves
refine_points: 3           #   in the box around the first posterior; the posterior from a local emulator on the box.
                           #   auto: two stages, except for a deposit map (one stage of map_design runs; true forces
map_design: 64             #   two stages, false one stage of n_design runs). docs/calibration.md has the measurements
refine_min_points: 8       # the local emulator's least design size (the nearest first-stage runs fill it)
refine_quantile: 0.005     # the box: the first posterior's [q, 1 - q] quantiles,
refine_pad: 0.25           #   widened by this share of their span on each side (and at least +-fd_step_deg)
gauss_newton: false        # after a one-stage posterior: Gauss-Newton on the solver from its estimate (2 x params
gauss_newton_iter: 4       #   solves for the slopes, then one a step) and the Laplace posterior; auto: for a deposit
                           #   map with noise > 0. Off by default: its intervals reach the bound but under-cover on
                           #   the second-order solver's map, which is not smooth at the bound's scale; with
                           #   reference.order=1 they cover (docs/calibration.md, results/calibration/report.md)
observed_area_m2: null     # a final wetted area (m^2, h > H0/50) to fit, e.g. a published run's
twins: null                # set by experiment=calibration_twins
pinn:                      # engine pinn: the angles trained with the PINN (calibration/pinn_engine.py)
  preset: lagrangian_data  #   the training preset (conf/experiment/) each member trains, on the observed points
  seeds: [0, 1, 2, 3, 4]   #   the ensemble (one member per seed; calibrate.workers train at once)
  lr: 0.01                 #   Adam's learning rate of the angles' unconstrained parameter
  warmup_steps: 150        #   steps with the angles fixed at the case's values first
  average_last: 0.1        #   a member's value: the angle's mean over this share of its last steps
  threads: 1               #   torch threads per member
  overrides: []            #   more training overrides, e.g. ["trainer.epochs=400"]
