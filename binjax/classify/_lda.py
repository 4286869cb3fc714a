"""Fisher's linear discriminant (paper 003's best classifier), as scikit-learn's
``LinearDiscriminantAnalysis(solver="eigen")`` computes it.

- ``means[k]``: class means; ``priors[k]``: class frequencies ``n_k / n``.
- Within-class scatter ``Sw = sum_k priors[k] * cov_k`` with the biased (``1 / n_k``) class
  covariances (sklearn's ``_class_cov``); total scatter ``St = cov(X)`` (``1 / n``); between-
  class scatter ``Sb = St - Sw``. With ``shrinkage=a`` every covariance is
  ``(1 - a) S + a * trace(S) / d * I`` (sklearn's float shrinkage).
- Discriminants: the generalized symmetric eigenproblem ``Sb v = lambda Sw v`` solved as
  LAPACK's ``sygvd`` (scipy's ``eigh(Sb, Sw)``) does: ``Sw = L L^T``,
  ``eigh(L^-1 Sb L^-T) = (lambda, u)``, ``v = L^-T u``, so ``V^T Sw V = I``; columns sorted by
  decreasing eigenvalue. Only the first ``min(K - 1, d)`` columns carry class separation
  (the rest span ``Sb``'s null space and are arbitrary there), as in sklearn.
- Prediction: the Gaussian shared-covariance rule of sklearn's eigen solver,
  ``coef = means V V^T`` (``= means Sw^-1``), ``intercept_k = -coef_k . means_k / 2 +
  log priors[k]``, ``score = X coef^T + intercept``, label = argmax. sklearn's ``tol`` is
  used only by its svd solver and has no counterpart here.
"""

from functools import partial

import equinox as eqx
import jax
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Float, Int

from ..errors import InputError
from ._common import UNKNOWN, check_features, encode_training_set, finite_rows


class LDA(eqx.Module):
    """A fitted Fisher discriminant (float64). K classes, d features, m discriminants.

    Fields:
        classes: (K,) int labels, ascending.
        means: (K, d) class means.
        priors: (K,) class frequencies in the training set.
        covariance: (d, d) within-class scatter ``Sw`` (prior-weighted biased covariances).
        scalings: (d, d) generalized eigenvectors, ``scalings^T Sw scalings = I``, columns by
            decreasing eigenvalue (sklearn's ``scalings_`` up to the sign of each column).
        eigenvalues: (d,) the eigenvalues in that order.
        coef: (K, d) ``means Sw^-1``; intercept: (K,). (sklearn keeps K rows too, except
            that for K == 2 it stores only ``coef[1] - coef[0]``.)
        n_components: m = min(K - 1, d), static.
    """

    classes: Int[Array, " K"]
    means: Float[Array, "K d"]
    priors: Float[Array, " K"]
    covariance: Float[Array, "d d"]
    scalings: Float[Array, "d d"]
    eigenvalues: Float[Array, " d"]
    coef: Float[Array, "K d"]
    intercept: Float[Array, " K"]
    n_components: int = eqx.field(static=True)


def _cov(X, w, shrinkage):
    """Weighted biased covariance: rows with weight w (0 or 1), normalised by sum(w)."""
    n = jnp.sum(w)
    mu = jnp.sum(X * w[:, None], axis=0) / n
    Xc = (X - mu) * w[:, None]
    S = Xc.T @ Xc / n
    d = X.shape[1]
    return (1.0 - shrinkage) * S + shrinkage * (jnp.trace(S) / d) * jnp.eye(d)


@partial(jax.jit, static_argnames=("n_classes",))
def _fit_core(X, codes, n_classes, shrinkage):
    onehot = (codes[:, None] == jnp.arange(n_classes)[None, :]).astype(X.dtype)
    counts = jnp.sum(onehot, axis=0)
    priors = counts / X.shape[0]
    means = (onehot.T @ X) / counts[:, None]
    covs = jax.vmap(lambda w: _cov(X, w, shrinkage), in_axes=1)(onehot)
    Sw = jnp.sum(priors[:, None, None] * covs, axis=0)
    St = _cov(X, jnp.ones(X.shape[0], X.dtype), shrinkage)
    Sb = St - Sw
    L = jnp.linalg.cholesky(Sw)
    A = jax.scipy.linalg.solve_triangular(L, Sb, lower=True)
    C = jax.scipy.linalg.solve_triangular(L, A.T, lower=True)
    C = 0.5 * (C + C.T)
    evals, U = jnp.linalg.eigh(C)
    V = jax.scipy.linalg.solve_triangular(L.T, U, lower=False)
    order = jnp.argsort(-evals, stable=True)
    evals, V = evals[order], V[:, order]
    coef = (means @ V) @ V.T
    intercept = -0.5 * jnp.sum(means * coef, axis=1) + jnp.log(priors)
    return means, priors, Sw, V, evals, coef, intercept


def fit_lda(
    X: Float[ArrayLike, "N d"], y: Int[ArrayLike, " N"], *, shrinkage: float | None = None
) -> LDA:
    """Fit Fisher's linear discriminant (sklearn ``LinearDiscriminantAnalysis(solver="eigen")``).

    SYNOPSIS
        model = fit_lda(features, labels); labels_hat = predict_lda(model, features)

    Args:
        X: (N, d) float64 features (paper 003: shape + GLCM texture features), any units, all
            finite.
        y: (N,) int labels >= 0 (e.g. 0..4 for classes A..E); at least two classes.
        shrinkage: None (empirical covariances, sklearn's default) or a float in [0, 1]
            (sklearn's fixed shrinkage; use it when a feature is constant or duplicated).

    Returns:
        LDA. Host-side checks (labels, NaN) then one jitted numeric core.

    Raises:
        InputError: one class only, non-finite features, non-integer or negative labels,
            ``N <= K``, or a singular within-class scatter (with the fix to apply).
    """
    X, codes, classes = encode_training_set(X, y, who="fit_lda")
    n_classes = classes.size
    if X.shape[0] <= n_classes:
        raise InputError(
            f"fit_lda: {X.shape[0]} samples for {n_classes} classes; it needs more samples "
            "than classes"
        )
    if shrinkage is not None and not 0.0 <= float(shrinkage) <= 1.0:
        raise InputError(f"fit_lda: shrinkage must be None or in [0, 1], got {shrinkage}")
    a = 0.0 if shrinkage is None else float(shrinkage)
    means, priors, Sw, V, evals, coef, intercept = _fit_core(
        jnp.asarray(X), jnp.asarray(codes), n_classes, a
    )
    if not bool(jnp.all(jnp.isfinite(V))):
        raise InputError(
            "fit_lda: the within-class scatter is singular (a constant or linearly dependent "
            "feature, or too few samples per class for d features); drop those features or "
            "pass shrinkage=0.1"
        )
    return LDA(
        classes=jnp.asarray(classes, dtype=jnp.int64),
        means=means,
        priors=priors,
        covariance=Sw,
        scalings=V,
        eigenvalues=evals,
        coef=coef,
        intercept=intercept,
        n_components=int(min(n_classes - 1, X.shape[1])),
    )


def transform_lda(model: LDA, X: Float[ArrayLike, "*N d"]) -> Float[Array, "*N m"]:
    """Project features onto the m = min(K - 1, d) Fisher discriminants (sklearn ``transform``).

    Args:
        model: LDA. X: (N, d) or (d,) features.

    Returns:
        (N, m) or (m,) float64 ``X @ scalings[:, :m]``: unit within-class variance along each
        discriminant, so Euclidean distances here are Mahalanobis (``Sw``) distances inside the
        discriminant subspace. jit / vmap.
    """
    X = check_features(X, model.means.shape[1], who="transform_lda")
    return _transform(model, X)


def decision_lda(model: LDA, X: Float[ArrayLike, "*N d"]) -> Float[Array, "*N K"]:
    """Per-class log-posterior scores up to a per-row constant, ``X @ coef^T + intercept``.

    Args:
        model: LDA. X: (N, d) or (d,) features.

    Returns:
        (N, K) or (K,) float64; sklearn's ``decision_function`` for K > 2 (for K == 2 sklearn
        returns ``s[:, 1] - s[:, 0]``). NaN rows give NaN scores. jit / vmap.
    """
    X = check_features(X, model.means.shape[1], who="decision_lda")
    return _decision(model, X)


def proba_lda(model: LDA, X: Float[ArrayLike, "*N d"]) -> Float[Array, "*N K"]:
    """Class posteriors ``softmax(decision_lda)`` (sklearn ``predict_proba``).

    Args:
        model: LDA. X: (N, d) or (d,) features.

    Returns:
        (N, K) or (K,) float64, rows summing to 1. jit / vmap.
    """
    X = check_features(X, model.means.shape[1], who="proba_lda")
    return jax.nn.softmax(_decision(model, X), axis=-1)


def predict_lda(model: LDA, X: Float[ArrayLike, "*N d"]) -> Int[Array, "*N"]:
    """Class labels: ``classes[argmax(decision_lda)]`` (sklearn ``predict``).

    Args:
        model: LDA. X: (N, d) or (d,) features.

    Returns:
        (N,) or () int labels; ``UNKNOWN`` (-1) for a row with a non-finite feature (never a
        trained class). jit / vmap.
    """
    X = check_features(X, model.means.shape[1], who="predict_lda")
    return _predict(model, X)


def fisher_distances(model: LDA, X: Float[ArrayLike, "*N d"]) -> Float[Array, "*N K"]:
    """Distance of each row to each class mean in the discriminant space (``transform_lda``).

    Args:
        model: LDA. X: (N, d) or (d,) features.

    Returns:
        (N, K) or (K,) float64, in units of the within-class standard deviation. jit / vmap.
    """
    X = check_features(X, model.means.shape[1], who="fisher_distances")
    return _distances(model, X)


@jax.jit
def _transform(model, X):
    return X @ model.scalings[:, : model.n_components]


@jax.jit
def _decision(model, X):
    return X @ model.coef.T + model.intercept


@jax.jit
def _predict(model, X):
    s = _decision(model, X)
    return jnp.where(finite_rows(X), model.classes[jnp.argmax(s, axis=-1)], UNKNOWN)


@jax.jit
def _distances(model, X):
    z = _transform(model, X)
    mz = model.means @ model.scalings[:, : model.n_components]
    diff = z[..., None, :] - mz
    return jnp.sqrt(jnp.sum(diff * diff, axis=-1))
