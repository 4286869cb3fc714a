"""Paper 003's maximum-slew-rate (MSR) filter for the ultrasonic delay: "A maximum slew rate
(MSR) non-linear filter [2] was used, applied to series of 10 samples (sampled at 2 Hz)".
Its reference [2] is not in the text; the reading here:

The probes are pressed on a still object, so the true delay can change only slowly: by at most
``max_slew`` (ns per second) times the time since the last trusted sample. The filter keeps a
running estimate of the delay, seeded by the window's median (robust while fewer than half
the samples are outliers), and visits the samples in time order: a sample whose change from
the running estimate exceeds ``max_slew * steps / rate_hz`` (steps = samples since the last
accepted one, the seed counting as accepted one step before the first sample) is rejected as
an impulse; an accepted sample replaces the estimate by the mean of the samples accepted so
far. The window's output is the mean of the accepted samples (NaN if none is accepted; a NaN
sample is never accepted).

Defaults: ``rate_hz`` = 2 (the paper), ``max_slew`` = 8 ns/s, i.e. 4 ns between consecutive
samples: four times a 1 ns read noise, far below the tens of ns of an impulse outlier.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
from jax import lax
from jaxtyping import Array, ArrayLike, Bool, Float, Int

from ..errors import InputError

MSR_WINDOW = 10
"""The paper's window: 10 samples."""
MSR_RATE_HZ = 2.0
"""The paper's sampling rate (Hz)."""


class MSRResult(eqx.Module):
    """The MSR filter's output for one window of n samples (batch dims in front under vmap).

    Fields:
        estimate: () float64 delay (the samples' unit, e.g. ns): mean of the accepted samples,
            NaN if none.
        accepted: (n,) bool, the samples kept.
        track: (n,) float64 running estimate after each sample.
        n_accepted: () int.
    """

    estimate: Float[Array, "*B"]
    accepted: Bool[Array, "*B n"]
    track: Float[Array, "*B n"]
    n_accepted: Int[Array, "*B"]


def msr_filter(
    samples: Float[ArrayLike, " n"],
    *,
    max_slew: float | Float[ArrayLike, ""] = 8.0,
    rate_hz: float = MSR_RATE_HZ,
) -> MSRResult:
    """Maximum-slew-rate filter of one window of ultrasonic delay samples (reading: module).

    SYNOPSIS
        delay_ns = msr_filter(reads_ns).estimate          # 10 reads at 2 Hz
        batch = jax.vmap(msr_filter)(windows_ns)           # (W, 10) windows

    Args:
        samples: (n,) float64 delays in time order (ns in paper 003; any unit, with
            ``max_slew`` in that unit per second). NaN samples are rejected.
        max_slew: the largest credible change of the true delay per second (> 0).
        rate_hz: sampling rate (Hz).

    Returns:
        MSRResult. jit / vmap / grad (through the accepted samples).
    """
    x = jnp.asarray(samples, jnp.float64)
    if x.ndim != 1 or x.shape[0] < 1:
        raise InputError(f"msr_filter: samples must be (n,) with n >= 1, got shape {x.shape}")
    if not float(rate_hz) > 0.0:
        raise InputError(f"msr_filter: rate_hz must be > 0, got {rate_hz}")
    if isinstance(max_slew, int | float) and not max_slew > 0.0:
        raise InputError(f"msr_filter: max_slew must be > 0, got {max_slew}")
    return _msr(x, jnp.asarray(max_slew, jnp.float64) / rate_hz)


@jax.jit
def _msr(x, step_bound):
    seed = jnp.nanmedian(x)

    def visit(carry, xk):
        est, total, count, steps = carry
        ok = jnp.abs(xk - est) <= step_bound * steps
        total = jnp.where(ok, total + xk, total)
        count = jnp.where(ok, count + 1, count)
        est = jnp.where(ok, total / jnp.maximum(count, 1), est)
        steps = jnp.where(ok, 1.0, steps + 1.0)
        return (est, total, count, steps), (ok, est)

    init = (seed, jnp.zeros((), jnp.float64), jnp.int32(0), jnp.ones((), jnp.float64))
    (_, total, count, _), (accepted, track) = lax.scan(visit, init, x)
    estimate = jnp.where(count > 0, total / jnp.maximum(count, 1), jnp.nan)
    return MSRResult(estimate=estimate, accepted=accepted, track=track, n_accepted=count)
