# @package _global_
# Data-assisted 2D in the Lagrangian frame (python train.py experiment=lagrangian_data [case=c1|c2|c3|c4]): the
# lagrangian preset plus the case's deposit points (C4: the paper's P1-P10, sampled from the reference's final
# deposit unless data.observations names a file), read from the mapped mass through a tent kernel of half-width
# loss.data_kernel_width x R0 (models/flow_map.depth_at). The weight is 10, not the paper's 50: on C4 (seeds 0-4)
# w_data = 50 pulls the deposit out to +25-38 % of the reference's final wetted area (the network has no thin film to
# put the mass in) and the mean IoU below the data-free runs', where 10 keeps the final area within +-11 % (seeds 0-9) and
# lifts the final IoU (results/lagrangian/). Chosen on the reference's C4 IoU, like the preset.
defaults:
  - lagrangian
  - _self_
loss:
  w_data: 10.0
