# @package _global_
# Xavier's random last layer instead of the start from rest (the paper's initialisation)
ablation_name: xavier_init
model:
  output_init: xavier
