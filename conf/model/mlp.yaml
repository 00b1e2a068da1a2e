# Fully connected tanh network (paper section 3): Xavier-uniform weights, zero biases, inputs scaled to [-1, 1].
width: 64
depth: 5            # hidden layers
activation: tanh
# output transform of h: none (1D, as in the paper) | softplus (2D, enforces h >= 0)
h_transform: none
