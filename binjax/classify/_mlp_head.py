"""A non-linear boundary (paper 003, Fig. 8): a classifier head on ``binjax.depth``'s
one-hidden-layer bipolar-sigmoid MLP.

Features are scaled onto [-1, 1] per feature (``binjax.depth.fit_feature_scale`` /
``scale_features``, the training set's min / max). Targets are bipolar: two classes use one
output, ``+target`` for ``classes[1]`` and ``-target`` for ``classes[0]`` (label = sign of the
output); K > 2 classes use K outputs, ``+target`` on the sample's class and ``-target`` on
the others (label = argmax). ``target`` defaults to 0.9: the bipolar sigmoid reaches +-1 only
at infinite weights. Trained by ``binjax.depth.train_lm`` (optimistix Levenberg-Marquardt on
the residuals) or ``train_backprop`` (the papers' batch back-propagation with momentum).
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Bool, Float, Int, PRNGKeyArray

from ..depth import MLPParams, fit_feature_scale, init_mlp, mlp_forward, scale_features
from ..depth import train_backprop as _train_backprop
from ..depth import train_lm as _train_lm
from ..errors import InputError
from ._common import UNKNOWN, check_features, encode_training_set, finite_rows


class MLPClassifier(eqx.Module):
    """A fitted MLP head (float64). d features, H hidden units, C outputs (1 for two classes).

    Fields:
        params: ``binjax.depth.MLPParams`` (W1 (H, d + 1), W2 (C, H + 1)).
        feature_scale: (2, d) training ``[[min...], [max...]]`` of each feature.
        classes: (K,) int labels, ascending.
        sse: () training sum-squared error of the returned weights (eq. 6 of papers 000/001).
        converged: () bool, the SSE reached the tolerance.
    """

    params: MLPParams
    feature_scale: Float[Array, "2 d"]
    classes: Int[Array, " K"]
    sse: Float[Array, ""]
    converged: Bool[Array, ""]


def fit_mlp_classifier(
    key: PRNGKeyArray,
    X: Float[ArrayLike, "N d"],
    y: Int[ArrayLike, " N"],
    *,
    n_hidden: int = 8,
    target: float = 0.9,
    method: str = "lm",
    max_steps: int = 300,
    tolerance: float = 1e-3,
) -> MLPClassifier:
    """Train a bipolar MLP head on features -> class (a non-linear decision boundary).

    SYNOPSIS
        head = fit_mlp_classifier(jax.random.key(0), X, y, n_hidden=8)
        labels = predict_mlp(head, X)

    Args:
        key: PRNG key for the initial weights (``binjax.depth.init_mlp``).
        X: (N, d) float64 features, finite. y: (N,) int labels >= 0, at least two classes.
        n_hidden: hidden units H.
        target: bipolar target magnitude in (0, 1).
        method: ``"lm"`` (``train_lm``: ``max_steps`` LM steps) or ``"backprop"``
            (``train_backprop``: ``max_steps`` epochs, lr 0.1, momentum 0.3).
        max_steps: most LM steps / epochs (static: the history buffer's length).
        tolerance: SSE at which training stops.

    Returns:
        MLPClassifier (``converged`` False is data, not an error).

    Raises:
        InputError: bad training set (see ``fit_lda``), bad ``method`` or ``target``.
    """
    X, codes, classes = encode_training_set(X, y, who="fit_mlp_classifier")
    if not 0.0 < float(target) < 1.0:
        raise InputError(f"fit_mlp_classifier: target must be in (0, 1), got {target}")
    if method not in ("lm", "backprop"):
        raise InputError(f"fit_mlp_classifier: method must be 'lm' or 'backprop', not {method!r}")
    n_classes = classes.size
    n_out = 1 if n_classes == 2 else n_classes
    if n_classes == 2:
        T = np.where(codes == 1, target, -target)[:, None]
    else:
        T = np.where(codes[:, None] == np.arange(n_classes)[None, :], target, -target)
    fs = fit_feature_scale(X)
    xs = scale_features(X, fs)
    p0 = init_mlp(key, n_inputs=X.shape[1], n_hidden=int(n_hidden), n_outputs=n_out)
    if method == "lm":
        res = _train_lm(p0, xs, T, tolerance=tolerance, max_steps=int(max_steps))
    else:
        res = _train_backprop(p0, xs, T, tolerance=tolerance, max_epochs=int(max_steps))
    return MLPClassifier(
        params=res.params,
        feature_scale=jnp.asarray(fs),
        classes=jnp.asarray(classes),
        sse=res.sse,
        converged=res.converged,
    )


def decision_mlp(model: MLPClassifier, X: Float[ArrayLike, "*N d"]) -> Float[Array, "*N C"]:
    """Net outputs on scaled features, in (-1, 1).

    Args:
        model: MLPClassifier. X: (N, d) or (d,) raw features (scaled inside).

    Returns:
        (N, C) or (C,) float64; C = 1 for two classes (> 0 means ``classes[1]``). jit / vmap.
    """
    X = check_features(X, model.feature_scale.shape[1], who="decision_mlp")
    return _decision(model, X)


def predict_mlp(model: MLPClassifier, X: Float[ArrayLike, "*N d"]) -> Int[Array, "*N"]:
    """Labels from ``decision_mlp``: sign (two classes) or argmax.

    Args:
        model: MLPClassifier. X: (N, d) or (d,) raw features.

    Returns:
        (N,) or () int labels; ``UNKNOWN`` (-1) for a non-finite row. jit / vmap.
    """
    X = check_features(X, model.feature_scale.shape[1], who="predict_mlp")
    return _predict(model, X)


@jax.jit
def _decision(model, X):
    return mlp_forward(model.params, scale_features(X, model.feature_scale))


@jax.jit
def _predict(model, X):
    s = _decision(model, X)
    if s.shape[-1] == 1:
        idx = (s[..., 0] > 0.0).astype(jnp.int32)
    else:
        idx = jnp.argmax(s, axis=-1)
    return jnp.where(finite_rows(X), model.classes[idx], UNKNOWN)
