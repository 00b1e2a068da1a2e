# @package _global_
# experiment=lagrangian: the release's pressure acceleration not built into the map (the network learns it)
ablation_name: no_release
model:
  release_time: 0.0
