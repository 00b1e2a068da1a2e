# @package _global_
# The paper's soft IC (IC loss, 4,000 points, half near the pile) instead of the pile built into the output
ablation_name: no_hard_ic
model:
  hard_ic: false
