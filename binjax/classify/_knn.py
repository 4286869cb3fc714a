"""Nearest-neighbour classifiers: k-NN on a stored set (Euclidean) and Hart's (1968)
condensed nearest neighbour, paper 003's NN and CNN.

Ties, as sklearn's ``KNeighborsClassifier(algorithm="brute")`` with uniform weights: among
equally distant stored samples the lowest stored index wins (a stable sort of the squared
distances ``sum((x - x_i)^2)``, computed per feature difference, not by the
``|x|^2 - 2 x.x_i + |x_i|^2`` expansion); among classes with equal votes the lowest class
index wins.

Hart's rule (``fit_condensed_nn``), in a fixed order: STORE starts with training sample 0;
a pass visits samples 0..N-1 in order and moves any sample not yet in STORE that 1-NN on the
current STORE misclassifies into STORE (STORE grows during the pass); passes repeat until one
adds nothing. (Hart's second and later passes go over GRABBAG only; skipping STORE's members
in a pass over the training set is the same thing.) One jitted ``lax.while_loop`` over passes,
a ``lax.fori_loop`` over samples.
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jax import lax
from jaxtyping import Array, ArrayLike, Float, Int

from ..errors import InputError
from ._common import UNKNOWN, check_features, encode_training_set, finite_rows


class KNN(eqx.Module):
    """A stored-sample classifier (float64). M stored samples, d features, K classes.

    Fields:
        X: (M, d) stored features.
        codes: (M,) int, index into ``classes`` of each stored sample.
        classes: (K,) int labels, ascending (every class of the training set, stored or not).
        index: (M,) int, row of each stored sample in the training set (ascending).
        k: neighbours that vote (static).
    """

    X: Float[Array, "M d"]
    codes: Int[Array, " M"]
    classes: Int[Array, " K"]
    index: Int[Array, " M"]
    k: int = eqx.field(static=True)


def fit_knn(X: Float[ArrayLike, "N d"], y: Int[ArrayLike, " N"], *, k: int = 1) -> KNN:
    """Store a training set for k-NN (paper 003's nearest-neighbour classifier: k = 1).

    Args:
        X: (N, d) float64 features, finite. y: (N,) int labels >= 0, at least two classes.
        k: neighbours that vote, 1 <= k <= N.

    Returns:
        KNN holding every sample. Raises InputError on bad input.
    """
    X, codes, classes = encode_training_set(X, y, who="fit_knn")
    if not 1 <= int(k) <= X.shape[0]:
        raise InputError(f"fit_knn: k must be in [1, {X.shape[0]}], got {k}")
    return KNN(
        X=jnp.asarray(X),
        codes=jnp.asarray(codes),
        classes=jnp.asarray(classes),
        index=jnp.arange(X.shape[0]),
        k=int(k),
    )


def _sqdist(x, S):
    d = S - x
    return jnp.sum(d * d, axis=-1)


@jax.jit
def _predict(model: KNN, X):
    return jnp.where(finite_rows(X), model.classes[_predict_codes(model, X)], UNKNOWN)


def _predict_codes(model: KNN, X):
    def one(x):
        d2 = _sqdist(x, model.X)
        nearest = jnp.argsort(d2, stable=True)[: model.k]
        votes = jnp.zeros(model.classes.shape[0], jnp.int32).at[model.codes[nearest]].add(1)
        return jnp.argmax(votes)

    if X.ndim == 1:
        return one(X)
    return jax.vmap(one)(X)


def predict_knn(model: KNN, X: Float[ArrayLike, "*N d"]) -> Int[Array, "*N"]:
    """k-NN labels (Euclidean; ties: lowest stored index, then lowest class).

    Args:
        model: KNN (``fit_knn`` or ``fit_condensed_nn``). X: (N, d) or (d,) features.

    Returns:
        (N,) or () int labels; ``UNKNOWN`` (-1) for a row with a non-finite feature. jit / vmap.
    """
    X = check_features(X, model.X.shape[1], who="predict_knn")
    return _predict(model, X)


@jax.jit
def _hart_core(X, codes):
    n = X.shape[0]
    store0 = jnp.zeros(n, bool).at[0].set(True)

    def visit(i, s):
        store, added = s
        d2 = jnp.where(store, _sqdist(X[i], X), jnp.inf)
        wrong = codes[jnp.argmin(d2)] != codes[i]
        move = wrong & ~store[i]
        return store.at[i].set(store[i] | move), added | move

    def cond(s):
        _, added, passes = s
        return added & (passes < n)

    def body(s):
        store, _, passes = s
        store, added = lax.fori_loop(0, n, visit, (store, jnp.array(False)))
        return store, added, passes + 1

    store, _, passes = lax.while_loop(cond, body, (store0, jnp.array(True), jnp.int32(0)))
    return store, passes


def fit_condensed_nn(X: Float[ArrayLike, "N d"], y: Int[ArrayLike, " N"]) -> KNN:
    """Hart's condensed nearest neighbour: a 1-NN store that classifies its training set.

    SYNOPSIS
        cnn = fit_condensed_nn(features, labels); cnn.index  # the rows kept

    Args:
        X: (N, d) float64 features, finite. y: (N,) int labels >= 0, at least two classes.

    Returns:
        KNN (k = 1) holding STORE (rows ``index`` of X, ascending); every training sample is
        classified correctly by it unless two identical feature rows carry different labels.
        Order and ties: see the module docstring.
    """
    X, codes, classes = encode_training_set(X, y, who="fit_condensed_nn")
    store, _ = _hart_core(jnp.asarray(X), jnp.asarray(codes))
    idx = np.flatnonzero(np.asarray(store))
    return KNN(
        X=jnp.asarray(X[idx]),
        codes=jnp.asarray(codes[idx]),
        classes=jnp.asarray(classes),
        index=jnp.asarray(idx),
        k=1,
    )
