# @package _global_
# 2D from physics alone (python train.py experiment=data_free [case=c1|c2|c3|pseudo2d_15|...]): the c4_cpu budget
# and ingredients with no deposit data, and collocation inside a front-speed bound computed from the scene's
# parameters (data.collocation_region=kinematic) instead of the reference's wetted region -- nothing here needs
# the answer. The paper could not do this (section 5.2: the network collapsed to h = u = v = 0).
defaults:
  - c4_cpu
  - _self_
loss:
  w_data: 0.0
data:
  collocation_region: kinematic
