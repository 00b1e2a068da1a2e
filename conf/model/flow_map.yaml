# The Lagrangian formulation (2D): the network is the flow map x = Phi(X, t) of the initial mass, so
# h = h0 / det(grad Phi) conserves mass exactly (models/formulations.FlowMapFormulation, docs/flow_map.md). Its
# collocation points are the mass's labels: it goes with data.collocation_region=labels.
defaults:
  - schema
  - _self_
_target_: avalanche_pinn.models.formulations.FlowMapFormulation
frame: lagrangian
width: 64
depth: 5            # hidden layers
