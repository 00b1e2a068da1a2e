# Training budget and Lightning Trainer settings. Every other key, its default and its meaning: TrainerConfig in
# src/avalanche_pinn/config.py.
defaults:
  - schema
  - _self_
epochs: 20000
