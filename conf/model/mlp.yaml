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
# the depth's blend tau_h = 1 - exp(-(t / hard_ic_time)^p): 1 blends h like u; 2 also gives h_t(0) = 0 (the mass
# balance at rest) whatever the network's depth at t = 0, so its mismatch with the pile is no mass source
hard_ic_depth_power: 1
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
# 2D: the depth output multiplied by sigmoid((r(t) + reach_margin - d) / reach_width), d the distance to the initial
# footprint and r(t) = 2 sqrt(g_z H0) t + g_x t^2 / 2 the front-speed bound (the kinematic collocation region's): no
# material beyond where material can be. Removes the film a data-free C4 network parks there early, but the volume
# then falls short and the footprint is no better (README): off
dry_beyond_reach: false
reach_margin: 0.02   # m
reach_width: 0.005   # m
# split_time > 0: two networks joined smoothly in time, N = (1 - g) N_early + g N_late, g rising from 0 to 1 over
# [split_time - split_width, split_time + split_width] (scene time units); N_late starts as a copy of N_early and has
# its own weights (and Adam statistics) for the late deposit (models/time_split.py). 0: one network (the paper)
split_time: 0.0
split_width: 0.05
# eulerian: the network maps (x, y, t) to (h, u, v) (the paper) | lagrangian (2D): it maps a column's label X and t to
# its position Phi(X, t); h = h0 / det(grad Phi) conserves mass exactly and the loss is the momentum balance per unit
# mass (models/flow_map.py, physics/lagrangian2d.py; goes with data.collocation_region=labels, no deposit data)
frame: eulerian
# lagrangian piles: a fifth input tanh((R0^2 - r^2) / (2 R0 w)) that resolves the smoothed rim's labels
rim_feature: true
# lagrangian piles: one more input (r^2 - R0^2) / (R_labels^2 - R0^2), which keeps resolving the rim's outer tail
# (r > R0 + 2 w) where the rim feature's tanh saturates: those columns become the front
tail_feature: false
# lagrangian piles: one more input tanh((R0^2 - r^2) / (2 R0 (w + c t))), c = sqrt(g_z H0), that widens with the
# release's rarefaction fan (a dam break's map is self-similar in (R0 - r) / (c t)); the rim feature at t = 0
fan_feature: false
# lagrangian: h = h0 / max(J, floor), and (floor - J)_+ / floor penalised (a fold, J <= 0, has no meaning)
jacobian_floor: 0.05
# lagrangian: t_r > 0 builds the release's pressure acceleration into the map, Phi += t^2 exp(-t / t_r) / 2 (-g_z grad h0),
# so the stiff initial rim acceleration is exact and the network learns the departure from it; 0: off
release_time: 0.0
# lagrangian: build the scene's mirror symmetry about y = y_c into the map (the layers see (Y - y_c)^2 and the
# cross-slope displacement is odd in Y - y_c), so no seed can break it; needs a symmetric scene (C1-C4, the strips)
mirror_y: false
