# The paper's 2D weights: w_pde = w_ic = w_bc = 1, w_data = 50 (every other key as in loss/default)
defaults:
  - default
  - _self_
w_data: 50.0
