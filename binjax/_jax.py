"""Imported by every JAX-using subpackage: binjax's geometry and calibration run in float64."""

import jax

jax.config.update("jax_enable_x64", True)
