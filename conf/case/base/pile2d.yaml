# @package _global_
# What the Maeno et al. (2013) piles C1-C4 share (paper Table cases_2d): a cylinder of radius R0 = 5 cm at the origin,
# released at rest; the domain, friction angles, density and the deposit points P1-P10; and the paper's 2D training
# settings as defaults (Table training_2d): trainer=paper is 500,000 Adam epochs + 1,000 L-BFGS steps, for a GPU.
# On a CPU use a preset, e.g. `python train.py experiment=lagrangian_data`. A pile file states only what differs.
defaults:
  - override /data: paper2d
  - override /loss: paper2d
  - override /optim: paper2d
  - override /trainer: paper
case:
  kind: pile2d            # pile2d | strip2d
  nondimensional: false   # SI units
  delta_deg: 28.0
  phi_deg: 24.0
  g_m_s2: 9.81
  rho_kg_m3: 1481.0
  R0_m: 0.05
  x_min: -0.4
  x_max: 0.8
  y_min: -0.4
  y_max: 0.4
  observations: null      # null: sample the paper's P1-P10 from the reference's final deposit; or a CSV path (x,y,t,h SI)
  # P1-P10 (paper Table data_points_c4, cm -> m): five on the centreline y = 0, five on the cross-slope line x = 0
  observation_points_m: [[-0.10, 0.0], [-0.05, 0.0], [0.05, 0.0], [0.10, 0.0], [0.25, 0.0], [0.0, -0.17], [0.0, -0.07], [0.0, -0.01], [0.0, 0.09], [0.0, 0.13]]
model:
  width: 64
  depth: 5
  h_transform: softplus
