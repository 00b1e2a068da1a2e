# The paper's formulation (section 3): a fully connected tanh network maps (x[, y], t) to (h, u[, v])
# (models/formulations.EulerianFormulation). Every other key, its default and its meaning: ModelConfig in
# src/avalanche_pinn/config.py.
defaults:
  - schema
  - _self_
width: 64
depth: 5            # hidden layers
