# Loss weights (paper: all 1). A term whose weight is 0, or that the scene lacks, is never built or computed.
w_pde: 1.0
w_ic: 1.0
w_bc: 1.0
w_data: 0.0
# 2D global volume constraint: mean over a few times of ((V(t) - V0) / V0)^2 (0: off, the paper)
w_volume: 0.0
# causal time weighting of the PDE residual (Wang et al. 2022; models/causal.py): chunk i of causal_chunks equal
# time chunks is weighted by exp(-causal_eps * sum of the earlier chunks' losses); 0: off (the paper)
causal_eps: 0.0
causal_chunks: 16
# time-balanced PDE loss (models/causal.py): chunk i of the same causal_chunks time chunks weighted by
# (mean over chunks / L_i)^time_balance, so that late, thin flow is not drowned by the early collapse; 0: off
time_balance: 0.0
