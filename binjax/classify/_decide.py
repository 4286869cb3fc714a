"""Paper 003's decision step: how sure the Fisher classifier is of each object, and which
behaviour (action) the arm takes.

The paper: "The resulting value of the cost function was 1.01 (<1.2), corresponding to an
object with unknown structure. Additional ultrasonic tests were needed for sorting." It gives
no formula. The reading here: the cost compares the predicted class with its strongest
rival, so that 1 means "on the border" and a large value "deep inside the class":

- ``kind="distance"`` (default): ``min_{k != c} D_k / D_c``, with D the Fisher distances
  (``fisher_distances``: Euclidean in the discriminant space, unit within-class variance) and
  c the predicted class. With equal priors c is the nearest class and the cost is the ratio
  of the two nearest class distances, >= 1; a prediction that the priors pull away from the
  nearest class gives a cost < 1 (uncertain as well).
- ``kind="odds"``: posterior odds of the predicted class against its strongest rival,
  ``P_c / max_{k != c} P_k`` (>= 1).

An object whose cost is below ``threshold`` (the paper's 1.2) is uncertain: behaviour
``ALPHA`` (ultrasonic sensing, the "direct feedback action": the arm touches the object with
the probes). A confident object gets its class's behaviour from ``class_behaviour``:
``BETA`` (colour sensing, the "indirect feedback action": the arm leaves the scene and the
vision computer grades the object by its colour) or ``GAMMA`` (remove object: grip it and drop
it into the bin of its class). A row with a non-finite feature gets ``NO_ACTION`` (-1): it is
left on the conveyor and reported (``fuse`` rejects it).
"""

from collections.abc import Sequence
from functools import partial

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float, Int

from ..errors import InputError
from ._common import UNKNOWN, check_features, finite_rows
from ._lda import LDA, decision_lda, fisher_distances

ALPHA = 0
"""Behaviour alpha: ultrasonic sensing (uncertain object)."""
BETA = 1
"""Behaviour beta: colour sensing (grade a confident object by its colour)."""
GAMMA = 2
"""Behaviour gamma: remove the object (grip, drop into its class's bin)."""
NO_ACTION = -1
"""No action: the object could not be classified (non-finite features)."""
COST_THRESHOLD = 1.2
"""The paper's threshold: a cost below it sends the object to the ultrasonic test."""


class Decision(eqx.Module):
    """Per-object outcome of ``decide`` (N objects).

    Fields:
        label: (N,) int predicted class label (``predict_lda``), ``UNKNOWN`` (-1) if unusable.
        cost: (N,) float64 cost (module docstring); NaN for an unusable row.
        behaviour: (N,) int ``ALPHA`` / ``BETA`` / ``GAMMA`` / ``NO_ACTION``.
    """

    label: Int[Array, "*N"]
    cost: Float[Array, "*N"]
    behaviour: Int[Array, "*N"]


def decision_cost(
    model: LDA, X: Float[ArrayLike, "*N d"], *, kind: str = "distance"
) -> Float[Array, "*N"]:
    """Paper 003's classification cost of each object (reading: module docstring).

    Args:
        model: LDA (``fit_lda``). X: (N, d) or (d,) features.
        kind: ``"distance"`` (ratio of Fisher distances, rival / predicted) or ``"odds"``
            (posterior odds, predicted / rival).

    Returns:
        (N,) or () float64, unitless; 1 on the class border, larger when surer; +inf for a
        row exactly on its class mean; NaN for a non-finite row. jit / vmap.
    """
    if kind not in ("distance", "odds"):
        raise InputError(f"decision_cost: kind must be 'distance' or 'odds', not {kind!r}")
    X = check_features(X, model.means.shape[1], who="decision_cost")
    return _cost(model, X, kind)


@partial(jax.jit, static_argnames=("kind",))
def _cost(model, X, kind):
    s = decision_lda(model, X)
    c = jnp.argmax(s, axis=-1)
    is_c = jnp.arange(s.shape[-1]) == c[..., None]
    if kind == "distance":
        D = fisher_distances(model, X)
        d_c = jnp.sum(jnp.where(is_c, D, 0.0), axis=-1)
        d_rival = jnp.min(jnp.where(is_c, jnp.inf, D), axis=-1)
        safe = jnp.where(d_c > 0.0, d_c, 1.0)
        cost = jnp.where(d_c > 0.0, d_rival / safe, jnp.inf)
    else:
        s_c = jnp.max(s, axis=-1)
        s_rival = jnp.max(jnp.where(is_c, -jnp.inf, s), axis=-1)
        cost = jnp.exp(s_c - s_rival)
    return jnp.where(finite_rows(X), cost, jnp.nan)


def decide(
    model: LDA,
    X: Float[ArrayLike, "*N d"],
    *,
    class_behaviour: Int[ArrayLike, " K"] | Sequence[int] | None = None,
    threshold: float = COST_THRESHOLD,
    kind: str = "distance",
) -> Decision:
    """Classify each object and choose its behaviour: ultrasonic if uncertain.

    SYNOPSIS
        dec = decide(lda, features, class_behaviour=[BETA, BETA, GAMMA, GAMMA, GAMMA])
        to_probe = dec.behaviour == ALPHA

    Args:
        model: LDA. X: (N, d) or (d,) features.
        class_behaviour: (K,) int, the behaviour (``BETA`` or ``GAMMA``) of a confident
            object of each class, in ``model.classes`` order; None: ``GAMMA`` for every class.
        threshold: a cost below it is uncertain -> ``ALPHA`` (the paper's 1.2).
        kind: the cost (``decision_cost``).

    Returns:
        Decision (label, cost, behaviour). jit / vmap (``class_behaviour`` an array).
    """
    if kind not in ("distance", "odds"):
        raise InputError(f"decide: kind must be 'distance' or 'odds', not {kind!r}")
    X = check_features(X, model.means.shape[1], who="decide")
    n_classes = model.classes.shape[0]
    if class_behaviour is None:
        table = jnp.full(n_classes, GAMMA, jnp.int32)
    else:
        table = jnp.asarray(class_behaviour, jnp.int32)
        if table.shape != (n_classes,):
            raise InputError(
                f"decide: class_behaviour must give one behaviour per class, shape "
                f"({n_classes},), got {table.shape}"
            )
        if not isinstance(class_behaviour, jax.core.Tracer):
            vals = np.asarray(class_behaviour)
            if not np.all(np.isin(vals, [BETA, GAMMA])):
                raise InputError(
                    "decide: class_behaviour entries must be BETA (1) or GAMMA (2); ALPHA is "
                    "chosen by the cost"
                )
    return _decide(model, X, table, threshold, kind)


@partial(jax.jit, static_argnames=("kind",))
def _decide(model, X, table, threshold, kind):
    c = jnp.argmax(decision_lda(model, X), axis=-1)
    ok = finite_rows(X)
    cost = _cost(model, X, kind)
    behaviour = jnp.where(cost < threshold, ALPHA, table[c])
    return Decision(
        label=jnp.where(ok, model.classes[c], UNKNOWN),
        cost=cost,
        behaviour=jnp.where(ok, behaviour, NO_ACTION),
    )
