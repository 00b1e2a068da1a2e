# Loss weights (paper: all 1). A term whose weight is 0, or that the scene lacks, is never built or computed.
w_pde: 1.0
w_ic: 1.0
w_bc: 1.0
w_data: 0.0
# 2D global volume constraint: mean over a few times of ((V(t) - V0) / V0)^2 (0: off, the paper)
w_volume: 0.0
# 2D: the volume term counts only the depth within the front-speed bound r(t) + 2 cm of the initial footprint
# (data/envelope.py), so a film beyond it cannot stand in for mass the pile has lost
volume_within_reach: false
# model.frame=lagrangian: each label's squared residual weighted (h0(X) / H0)^p, so columns count by their mass
# (p = 1) rather than by their area in label space (0: off); the smoothed rim's thin tail is 40 % of a pile's labels
# and 8 % of its mass. experiment=lagrangian uses p = 0.5 (README)
mass_power: 0.0
# model.frame=lagrangian with w_data > 0: the depth at an observation point is the mapped labels' volume summed with a
# tent kernel of this half-width (in units of the pile's radius R0, a strip's half-width; C4: 25 mm), and the data
# term is measured relative to H0 (models/flow_map.depth_at). 0.5, not the reference's 5 mm cell (0.1): through a
# narrow kernel the network fits a point by moving columns around it (C4, w_data = 50, seeds 0 / 1: depth RMSE at
# P1-P10 9.3 / 13.2 mm at 0.1, 6.4 / 7.0 mm at 0.5, the IoU the same within the noise; README)
data_kernel_width: 0.5
