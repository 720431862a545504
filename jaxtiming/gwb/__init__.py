"""Stochastic gravitational-wave background generators."""
