# The paper's 2D weights: w_pde = w_ic = w_bc = 1, w_data = 50
w_pde: 1.0
w_ic: 1.0
w_bc: 1.0
w_data: 50.0
# 2D global volume constraint: mean over a few times of ((V(t) - V0) / V0)^2 (0: off, the paper)
w_volume: 0.0
