# @package _global_
# The volume term over the whole domain instead of only inside the front-speed bound
ablation_name: plain_volume
loss:
  volume_within_reach: false
