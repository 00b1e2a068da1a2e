# Fully connected tanh network (paper section 3). Every other key, its default and its meaning: ModelConfig in
# src/avalanche_pinn/config.py.
defaults:
  - schema
  - _self_
width: 64
depth: 5            # hidden layers
