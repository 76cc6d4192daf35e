"""Planners: vehicle dynamics, sampler, costs, projection, LQR and the six planners."""
