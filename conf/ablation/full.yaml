# @package _global_
# The data-free configuration as it is (python train.py -m experiment=data_free +ablation=full,no_hard_ic,...)
ablation_name: full
