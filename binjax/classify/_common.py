"""Shared checks for the classifiers: label encoding on the host, feature-count checks that
hold under ``jit`` (shapes are static), and the reserved label ``UNKNOWN`` (-1)."""

import jax.numpy as jnp
import numpy as np

from ..errors import InputError

UNKNOWN = -1
"""Label returned for a row that cannot be classified (a non-finite feature). Training labels
must be non-negative, so -1 never names a trained class: it is never a paper class."""


def encode_training_set(X, y, *, who: str, min_classes: int = 2):
    """Host-side checks of a training set; returns (X float64 numpy, codes int, classes int).

    ``codes[i]`` indexes ``classes`` (ascending, as ``np.unique``)."""
    X = np.asarray(X, dtype=np.float64)
    y = np.asarray(y)
    if X.ndim != 2 or X.shape[0] < 1 or X.shape[1] < 1:
        raise InputError(f"{who}: X must be (n_samples, n_features), got shape {X.shape}")
    if y.shape != (X.shape[0],):
        raise InputError(
            f"{who}: y must be ({X.shape[0]},) labels, one per row of X, got shape {y.shape}"
        )
    if not np.all(np.isfinite(X)):
        bad = np.flatnonzero(~np.all(np.isfinite(X), axis=1))
        raise InputError(
            f"{who}: X has non-finite features in rows {bad[:10].tolist()}"
            f"{' ...' if bad.size > 10 else ''}; drop or impute those rows before fitting"
        )
    if y.dtype.kind not in "iub":
        if y.dtype.kind == "f" and np.all(np.isfinite(y)) and np.all(y == np.round(y)):
            y = y.astype(np.int64)
        else:
            raise InputError(
                f"{who}: y must hold integer class labels (e.g. 0..4 for classes A..E), "
                f"got dtype {y.dtype}; encode the labels as integers first"
            )
    y = y.astype(np.int64)
    if np.any(y < 0):
        raise InputError(
            f"{who}: labels must be >= 0 (-1 is reserved for 'unknown'); got {int(y.min())}"
        )
    classes, codes = np.unique(y, return_inverse=True)
    if classes.size < min_classes:
        raise InputError(
            f"{who}: the training set holds {classes.size} class "
            f"({classes.tolist()}); it needs at least {min_classes}: add samples of the "
            "other classes"
        )
    return X, codes.astype(np.int64), classes


def check_features(X, n_features: int, *, who: str):
    """(N, d) or (d,) float64 features with ``d == n_features`` (a static shape check)."""
    X = jnp.asarray(X, dtype=jnp.float64)
    if X.ndim not in (1, 2) or X.shape[-1] != n_features:
        raise InputError(
            f"{who}: the model was fitted on {n_features} features, got X of shape "
            f"{X.shape}; pass (n_samples, {n_features}) in the training set's feature order"
        )
    return X


def finite_rows(X):
    """(...,) bool: every feature of the row is finite."""
    return jnp.all(jnp.isfinite(X), axis=-1)
