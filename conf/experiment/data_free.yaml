# @package _global_
# 2D from physics alone (python train.py experiment=data_free [case=c1|c2|c3|pseudo2d_15|...]): the c4_cpu budget
# and ingredients with no deposit data, collocation inside a front-speed bound computed from the scene's
# parameters (data.collocation_region=kinematic) instead of the reference's wetted region -- nothing here needs
# the answer -- collocation times uniform in log(1 + t / 10 ms), twice the points, an average of the weights, and
# half the epochs.
# The paper could not do this (section 5.2: the network collapsed to h = u = v = 0).
defaults:
  - c4_cpu
  - _self_
loss:
  w_data: 0.0
  # the volume term counts only the depth within the front-speed bound (+ 2 cm): the thin film the network parks
  # beyond it early cannot stand in for the pile's mass (with output_init=zero: C4 V/V0 min 0.950-0.979, mean IoU
  # 67.7 % over seeds 0-3 against 66.3 % without it; over seeds 0-5 67.3 %, V/V0 >= 0.95 in 5 of 6; results/data_free/)
  volume_within_reach: true
model:
  # start from rest (u = v = 0, a uniform dry level, the last layer's weights zero) instead of Xavier's random
  # velocity field of the order of the flow's own speed: C4 mean IoU 66.3 % over seeds 0-3 against 62.4 %, the
  # spread 63.9-70.0 % against 52.9-71.1 % (results/data_free/)
  output_init: zero
data:
  collocation_region: kinematic
  # twice c4_cpu's points: over 4 C4 runs V/V0 stayed >= 0.972 at every snapshot (8,000 points: >= 0.95 in 7 of 10
  # runs, down to 0.885) and the mean IoU was 62.4 % (58.3 %); ~2x the time per step (results/data_free/)
  n_collocation: 16000
  # as many points in the first 10 ms as in each later factor-of-e span, matching model.time_warp = 0.01: without
  # data nothing else stops the network from jumping from the pile to a thin sheet within the first milliseconds
  # (C4 mean IoU 3.5 % with the mixed times, 45 % with Beta(1, 3), 46-73 % over ten runs with these; results/data_free/).
  # The strips, which flow for the whole window instead of collapsing and stopping, keep their volume better with
  # half of the points uniform: experiment=data_free_strip
  time_distribution: log
  log_time_scale: 0.01
optim:
  # the average of the weights over the Adam stage is scored and kept: the raw weights wander by several IoU points
  # from one point set (resampled every 250 steps) to the next
  ema_decay: 0.995
trainer:
  # chosen on C4 (IoU peaks at 1,000-1,750 epochs, then drifts down as the late deposit creeps on); the other scenes
  # run at the same budget
  epochs: 1500
