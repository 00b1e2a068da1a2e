# Fully connected tanh network (paper section 3): Xavier-uniform weights, zero biases, inputs scaled to [-1, 1].
width: 64
depth: 5            # hidden layers
activation: tanh
# output transform of h: none (1D, as in the paper) | softplus (2D, enforces h >= 0)
h_transform: none
# 2D output scaling: none (the paper: outputs in SI units) | scene (h = H0 * out_h, u, v = sqrt(g_z H0) * out_u,v,
# so the network works with O(1) numbers and a dry h is reached at a moderate negative pre-activation)
output_scaling: none
# initial condition built into the output: h = (1 - tau) h0 + tau N_h, u = tau N_u, tau = 1 - exp(-t / hard_ic_time)
# (scene time units); the IC loss then disappears. false: the paper's soft IC loss
hard_ic: false
hard_ic_time: 0.05
# 2D piles with hard_ic: the cylinder's vertical wall smoothed over this width (m), h0 = H0 (1 + tanh((R0 - r)/w)) / 2.
# The sharp wall has zero gradient wherever autograd sees it, so the network would feel no pressure at the rim.
# 0: the sharp cylinder (strips ignore it: their parabola is continuous)
hard_ic_edge_width: 0.0
# t_c > 0: the network sees T(t) = t_max log(1 + t/t_c) / log(1 + t_max/t_c) instead of t (scene time units), so a
# stiff early transient lasting a few t_c gets a fair share of the input range; 0: plain t (the paper)
time_warp: 0.0
# last layer's weights: xavier (the paper) | zero (start from rest, u = v = 0 and a uniform h, whatever the seed)
output_init: xavier
# initial bias of the h output (0: the paper's zero biases; negative: start from a dry domain)
h_bias_init: 0.0
# eulerian: the network maps (x, y, t) to (h, u, v) (the paper) | lagrangian (2D): it maps a column's label X and t to
# its position Phi(X, t); h = h0 / det(grad Phi) conserves mass exactly and the loss is the momentum balance per unit
# mass (models/flow_map.py, physics/lagrangian2d.py; goes with data.collocation_region=labels, no deposit data)
frame: eulerian
# lagrangian piles: a fifth input tanh((R0^2 - r^2) / (2 R0 w)) that resolves the smoothed rim's labels
rim_feature: true
# lagrangian: h = h0 / max(J, floor), and (floor - J)_+ / floor penalised (a fold, J <= 0, has no meaning)
jacobian_floor: 0.05
# lagrangian: t_r > 0 builds the release's pressure acceleration into the map, Phi += t^2 exp(-t / t_r) / 2 (-g_z grad h0),
# so the stiff initial rim acceleration is exact and the network learns the departure from it; 0: off
release_time: 0.0
