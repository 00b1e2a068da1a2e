# The paper's 2D weights: w_pde = w_ic = w_bc = 1, w_data = 50
w_pde: 1.0
w_ic: 1.0
w_bc: 1.0
w_data: 50.0
# 2D global volume constraint: mean over a few times of ((V(t) - V0) / V0)^2 (0: off, the paper)
w_volume: 0.0
# 2D: none (the paper) | depth: momentum residuals times H0 / (h + depth_floor_fraction H0), h not differentiated --
# accelerations instead of O(h) forces, so the thin late deposit (which must come to rest) is not drowned out by
# the tall early pile
momentum_scaling: none
depth_floor_fraction: 0.02
