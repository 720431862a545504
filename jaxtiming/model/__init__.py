"""The timing model as pure JAX functions, one effect per module."""
