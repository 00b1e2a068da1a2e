# @package _global_
# 2D from physics alone in the Lagrangian frame (python train.py experiment=lagrangian [case=c1|c2|c3|c4|...]):
# the network is the flow map of the initial mass, x = Phi(X, t), so h = h0 / det(grad Phi) conserves mass exactly,
# every collocation point is a column of material (no dry domain, no envelope, no volume term) and the loss is the
# momentum balance per unit mass along the columns' paths (models/flow_map.py, physics/lagrangian2d.py).
# The data_free budget: log-uniform times, the weight average, Adam with an exponential decay.
defaults:
  - data_free
  - _self_
model:
  frame: lagrangian
data:
  collocation_region: labels
