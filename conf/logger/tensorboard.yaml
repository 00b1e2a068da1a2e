# TensorBoard logs in <run dir>/tb (open with: tensorboard --logdir outputs)
kind: tensorboard
