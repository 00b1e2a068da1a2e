# @package _global_
# The strips from physics alone (python train.py experiment=data_free_strip case=pseudo2d_15|pseudo2d_20|pseudo2d_30):
# the data-free preset with half of the collocation times uniform over the window and half uniform in
# log(1 + t / 10 ms). A strip flows for the whole window instead of collapsing and stopping like a pile, and with
# the piles' log times alone it loses mass late (V/V0 min 0.930-0.941); with these and 8,000 points it kept
# V/V0 >= 0.95 at every snapshot in all five runs measured (0.951-0.971), with the piles' 16,000 points in two of
# three (0.943 / 0.946 / 0.951 on 15 / 20 / 30 deg) -- so the strips keep 8,000 (results/data_free/).
defaults:
  - data_free
  - override /case: pseudo2d_15
  - _self_
data:
  time_distribution: log_mixed
  n_collocation: 8000
# the strips keep Xavier's start and the plain volume term (the piles' preset changed both in commit 08266fb): with a
# start from rest 3 of 5 strip runs ended with a front that hardly moved and IoU 37-44 % (results/data_free/)
model:
  output_init: xavier
loss:
  volume_within_reach: false
