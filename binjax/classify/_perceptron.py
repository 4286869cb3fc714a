"""The perceptron (paper 003), step for step as scikit-learn's
``Perceptron(shuffle=False, penalty=None)`` (``SGDClassifier(loss="perceptron",
learning_rate="constant")``, ``_plain_sgd`` in ``sklearn/linear_model/_sgd_fast.pyx.tp``):

- Binary (K == 2): one weight vector, targets ``+1`` for ``classes[1]``, ``-1`` otherwise.
  K > 2: one-vs-all, K independent binary fits (class k against the rest), each from zero.
- Each epoch visits the samples in their given order (``shuffle=False``). For sample
  ``(x, y)``: ``p = w . x + b`` (the dot product summed feature by feature in order, as the
  Cython loop); if ``y p <= 0`` (the hinge with threshold 0; a point on the boundary counts as
  wrong) then ``w += x * (eta0 * y)`` and, with ``fit_intercept``, ``b += eta0 * y``.
- The loss of the epoch, ``sum max(0, -y p)`` with p before each update, divided by N, is the
  objective of sklearn's stopping rule: with ``tol`` (not None) an epoch whose objective is
  ``> best - tol`` counts as "no improvement" (else the count resets), ``best`` the lowest
  objective so far; ``n_iter_no_change`` such epochs in a row stop the fit. ``tol=None`` runs
  exactly ``max_iter`` epochs. ``n_iter`` is the epochs run (the maximum over the one-vs-all
  fits, as sklearn's ``n_iter_``).
- No averaging (sklearn's Perceptron has none), no penalty, no class or sample weights, no
  early stopping on a validation split; the constant learning rate makes sklearn's ``t_``
  irrelevant. sklearn raises on a non-finite weight; here the fit returns it (check
  ``jnp.isfinite(model.coef)``).
"""

from functools import partial

import equinox as eqx
import jax
import jax.numpy as jnp
from jax import lax
from jaxtyping import Array, ArrayLike, Float, Int

from ..errors import InputError
from ._common import UNKNOWN, check_features, encode_training_set, finite_rows


class Perceptron(eqx.Module):
    """A fitted perceptron (float64). C = 1 weight vector for K == 2 classes, else C = K.

    Fields:
        coef: (C, d) weights (sklearn's ``coef_``).
        intercept: (C,) biases (sklearn's ``intercept_``).
        classes: (K,) int labels, ascending.
        n_iter: () int, epochs run (sklearn's ``n_iter_``).
    """

    coef: Float[Array, "C d"]
    intercept: Float[Array, " C"]
    classes: Int[Array, " K"]
    n_iter: Int[Array, ""]


def _dot_in_order(w, x):
    acc = w[0] * x[0]
    for j in range(1, x.shape[0]):
        acc = acc + w[j] * x[j]
    return acc


def _binary_fit(X, t, eta0, max_iter, tol, n_iter_no_change, fit_intercept):
    """One binary fit; t in {-1, +1}. tol = -inf disables the stopping rule."""
    n = X.shape[0]

    def step(carry, xt):
        w, b, loss = carry
        x, y = xt
        p = _dot_in_order(w, x) + b
        z = p * y
        wrong = z <= 0.0
        loss = loss + jnp.where(wrong, -z, 0.0)
        u = eta0 * y
        w = jnp.where(wrong, w + x * u, w)
        b = jnp.where(wrong & fit_intercept, b + u, b)
        return (w, b, loss), None

    def cond(s):
        _, _, epoch, _, stale = s
        return (epoch < max_iter) & (stale < n_iter_no_change)

    def body(s):
        w, b, epoch, best, stale = s
        (w, b, loss), _ = lax.scan(step, (w, b, jnp.zeros((), X.dtype)), (X, t))
        obj = loss / n
        no_gain = (tol > -jnp.inf) & (obj > best - tol)
        stale = jnp.where(no_gain, stale + 1, jnp.int32(0))
        return w, b, epoch + 1, jnp.minimum(best, obj), stale

    w0, b0 = jnp.zeros(X.shape[1], X.dtype), jnp.zeros((), X.dtype)
    init = (w0, b0, jnp.int32(0), jnp.asarray(jnp.inf, X.dtype), jnp.int32(0))
    w, b, epoch, _, _ = lax.while_loop(cond, body, init)
    return w, b, epoch


@partial(jax.jit, static_argnames=("n_classes", "max_iter", "n_iter_no_change", "fit_intercept"))
def _fit_core(X, codes, n_classes, eta0, max_iter, tol, n_iter_no_change, fit_intercept):
    positives = jnp.array([1]) if n_classes == 2 else jnp.arange(n_classes)
    T = jnp.where(codes[None, :] == positives[:, None], 1.0, -1.0)
    fit = partial(
        _binary_fit,
        eta0=eta0,
        max_iter=max_iter,
        tol=tol,
        n_iter_no_change=n_iter_no_change,
        fit_intercept=fit_intercept,
    )
    W, b, epochs = jax.vmap(lambda t: fit(X, t))(T)
    return W, b, jnp.max(epochs)


def fit_perceptron(
    X: Float[ArrayLike, "N d"],
    y: Int[ArrayLike, " N"],
    *,
    eta0: float = 1.0,
    max_iter: int = 1000,
    tol: float | None = 1e-3,
    n_iter_no_change: int = 5,
    fit_intercept: bool = True,
) -> Perceptron:
    """Fit the perceptron as sklearn ``Perceptron(shuffle=False, ...)`` with the same options.

    SYNOPSIS
        model = fit_perceptron(X, y, max_iter=50, tol=None)

    Args:
        X: (N, d) float64 features, finite. y: (N,) int labels >= 0, at least two classes.
        eta0: learning rate (sklearn ``eta0``), > 0.
        max_iter: most epochs (sklearn ``max_iter``).
        tol: stopping tolerance on the epoch's mean perceptron loss, or None for exactly
            ``max_iter`` epochs (sklearn ``tol``; default 1e-3 as sklearn).
        n_iter_no_change: epochs without improvement that stop the fit (sklearn's 5).
        fit_intercept: learn the bias (sklearn ``fit_intercept``).

    Returns:
        Perceptron (the algorithm: module docstring). One jitted program (the one-vs-all fits
        vmapped); recompiles per (N, d, K, max_iter).

    Raises:
        InputError: one class, non-finite features, bad labels, eta0 <= 0 or max_iter < 1.
    """
    X, codes, classes = encode_training_set(X, y, who="fit_perceptron")
    if not float(eta0) > 0.0:
        raise InputError(f"fit_perceptron: eta0 must be > 0, got {eta0}")
    if int(max_iter) < 1 or int(n_iter_no_change) < 1:
        raise InputError("fit_perceptron: max_iter and n_iter_no_change must be >= 1")
    W, b, n_iter = _fit_core(
        jnp.asarray(X),
        jnp.asarray(codes),
        int(classes.size),
        float(eta0),
        int(max_iter),
        -jnp.inf if tol is None else float(tol),
        int(n_iter_no_change),
        bool(fit_intercept),
    )
    return Perceptron(coef=W, intercept=b, classes=jnp.asarray(classes), n_iter=n_iter)


def decision_perceptron(model: Perceptron, X: Float[ArrayLike, "*N d"]) -> Float[Array, "*N C"]:
    """``X @ coef^T + intercept`` (sklearn ``decision_function``; C = 1 column for two classes).

    Args:
        model: Perceptron. X: (N, d) or (d,) features.

    Returns:
        (N, C) or (C,) float64. jit / vmap.
    """
    X = check_features(X, model.coef.shape[1], who="decision_perceptron")
    return _decision(model, X)


def predict_perceptron(model: Perceptron, X: Float[ArrayLike, "*N d"]) -> Int[Array, "*N"]:
    """Labels: two classes ``classes[score > 0]``, else ``classes[argmax]`` (sklearn ``predict``).

    Args:
        model: Perceptron. X: (N, d) or (d,) features.

    Returns:
        (N,) or () int labels; ``UNKNOWN`` (-1) for a non-finite row. jit / vmap.
    """
    X = check_features(X, model.coef.shape[1], who="predict_perceptron")
    return _predict(model, X)


@jax.jit
def _decision(model, X):
    return X @ model.coef.T + model.intercept


@jax.jit
def _predict(model, X):
    s = _decision(model, X)
    if model.coef.shape[0] == 1:
        idx = (s[..., 0] > 0.0).astype(jnp.int32)
    else:
        idx = jnp.argmax(s, axis=-1)
    return jnp.where(finite_rows(X), model.classes[idx], UNKNOWN)
