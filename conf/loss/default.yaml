# Loss weights (paper: all 1). A term whose weight is 0, or that the scene lacks, is never built or computed.
w_pde: 1.0
w_ic: 1.0
w_bc: 1.0
w_data: 0.0
