# Finite-volume reference solver settings (python reference.py reference.dx=0.0025 ...).
# The defaults solve the paper's equations (k_ap = 1) with a careful second-order scheme.
dx: 0.005              # 2D cell size (m)
dx_1d: 0.01            # 1D cell size (non-dimensional, the sh1d scenes)
cfl: 0.45              # dt = cfl / max((|u|+c)/dx + (|v|+c)/dy); must be in (0, 1]
order: 2               # 1: first-order Godunov | 2: MUSCL + SSP-RK2
limiter: minmod        # minmod | mc | vanleer
riemann: hll
earth_pressure: unity  # unity (k_ap = 1, the paper) | active_passive (Savage-Hutter k_act/pass, TITAN2D's default)
stopping: clamp        # clamp: friction after the explicit update, clamped at zero momentum | none (explicit)
sign_dead_zone: 0.0    # |du/dy|, |dv/dx| (1/s) below which sgn() is 0 in the internal-friction terms
h_dry: 1.0e-6          # depth below which a cell's velocity is 0 (m; 1D: non-dimensional)
wet_box: true          # compute only on the wet cells' bounding box + stencil margin (false: whole domain)
n_snapshots: 20        # uniform snapshot times on [0, t_max], plus the case's profile/contour times
snapshot_times: null   # extra snapshot times (list)
diag_dt: 0.01          # spacing of the diagnostics.csv rows (s)
supersample: 8         # sub-samples per cell side for the cell-averaged initial condition
max_steps: 2000000
cache: true            # reuse a result with the same content hash (scene + these settings)
cache_dir: null        # null: $AVALANCHE_PINN_CACHE, else <repo>/.cache/reference
progress: true         # print the simulated time every ~2 s of wall time
threads: 1             # 2: run the x and y flux sweeps in two threads (numpy releases the GIL; helps on idle cores)
