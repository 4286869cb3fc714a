"""The papers' depth network: 10 inputs, H hidden (000: 5 in the text, 18 in Table 1; 001: 5),
1 output; bipolar sigmoid everywhere; bias inputs 1.0; trained by batch back-propagation with
momentum (lr 0.1, momentum 0.3) until the sum-squared error (eq. 6) <= the tolerance.

Conventions (the papers leave these open; chosen here, used everywhere):

- ``W1`` (H, n_in + 1), ``W2`` (n_out, H + 1): row j holds neuron j's incoming weights, the
  last column multiplies the bias input 1.0.
- Initialisation (eq. 5): uniform in [-0.5, 0.5], then each neuron's incoming weights from
  the *input units* (the bias weight excluded, as eq. 5 sums over the n input units) scaled to
  unit Euclidean length.
- Back-propagation (Fausett's "conventional" rule): the update follows the gradient of
  SSE / 2 summed over the whole batch, ``dW(e) = lr * (-dE/dW) + momentum * dW(e - 1)``.
- Epoch e computes the SSE of the current weights (eq. 6, summed over samples and outputs)
  and stops before updating if it is <= tolerance; ``epochs`` counts the updates made.
- Inputs and targets are in the bipolar range: features scaled onto [-1, 1]
  (``scale_features``), depths onto [-0.8, 0.8] (``z_to_target``).
"""

import equinox as eqx
import jax
import jax.numpy as jnp
import optimistix as optx
from jax import lax
from jaxtyping import Array, ArrayLike, Bool, Float, Int, PRNGKeyArray

from ..errors import InputError


class MLPParams(eqx.Module):
    """Weights of the one-hidden-layer net (float64).

    Fields:
        W1: (H, n_in + 1) hidden-layer weights, last column the bias weight.
        W2: (n_out, H + 1) output-layer weights, last column the bias weight.
    """

    W1: Float[Array, "H n1"]
    W2: Float[Array, "m H1"]


class TrainResult(eqx.Module):
    """Outcome of a training run.

    Fields:
        params: trained MLPParams.
        sse_history: (max_epochs + 1,) float64: entry e is the SSE (eq. 6) after e updates,
            NaN after the last epoch (the error-vs-epoch figure: ``sse_history[:epochs + 1]``).
            For ``train_lm``: the SSE after each LM step.
        epochs: () int, weight updates made (backprop epochs; LM steps).
        converged: () bool, SSE <= tolerance reached.
        sse: () float64, SSE of the returned params.
    """

    params: MLPParams
    sse_history: Float[Array, " E"]
    epochs: Int[Array, ""]
    converged: Bool[Array, ""]
    sse: Float[Array, ""]


def bipolar_sigmoid(x: Array) -> Array:
    """``f(x) = 2 / (1 + exp(-x)) - 1`` (= tanh(x / 2)), range (-1, 1). jit / vmap / grad."""
    return 2.0 / (1.0 + jnp.exp(-x)) - 1.0


def init_mlp(
    key: PRNGKeyArray, *, n_inputs: int = 10, n_hidden: int = 5, n_outputs: int = 1
) -> MLPParams:
    """Initial weights: uniform in [-0.5, 0.5], then eq. 5 (unit-length input weights per neuron).

    Args:
        key: JAX PRNG key.
        n_inputs, n_hidden, n_outputs: layer sizes (papers: 10, 5 or 18, 1).

    Returns:
        MLPParams, float64.
    """
    if min(n_inputs, n_hidden, n_outputs) < 1:
        raise InputError("init_mlp: every layer needs at least one unit")
    k1, k2 = jax.random.split(key)
    W1 = jax.random.uniform(k1, (n_hidden, n_inputs + 1), jnp.float64, -0.5, 0.5)
    W2 = jax.random.uniform(k2, (n_outputs, n_hidden + 1), jnp.float64, -0.5, 0.5)
    return MLPParams(W1=normalize_incoming(W1), W2=normalize_incoming(W2))


def normalize_incoming(W: Float[Array, "p n1"]) -> Float[Array, "p n1"]:
    """Eq. 5: scale each row's input weights (all columns but the last, the bias) to unit length.

    Args:
        W: (p, n + 1) weights, row j = neuron j's incoming weights, bias last.

    Returns:
        (p, n + 1) with ``sum_i W[j, i]^2 = 1`` over i < n; the bias column unchanged.
    """
    norm = jnp.sqrt(jnp.sum(W[:, :-1] ** 2, axis=1, keepdims=True))
    return W.at[:, :-1].set(W[:, :-1] / norm)


def _with_bias(x):
    return jnp.concatenate([x, jnp.ones(x.shape[:-1] + (1,), x.dtype)], axis=-1)


def _forward(params: MLPParams, x):
    h = bipolar_sigmoid(_with_bias(x) @ params.W1.T)
    y = bipolar_sigmoid(_with_bias(h) @ params.W2.T)
    return h, y


def mlp_forward(params: MLPParams, x: Float[ArrayLike, "*b n"]) -> Float[Array, "*b m"]:
    """Net output ``y = f(W2 [f(W1 [x, 1]), 1])``.

    Args:
        params: MLPParams.
        x: (..., n_in) scaled features (bipolar range).

    Returns:
        (..., n_out) float64 in (-1, 1). jit / vmap / grad.
    """
    return _forward(params, jnp.asarray(x, jnp.float64))[1]


def sse(
    params: MLPParams, x: Float[ArrayLike, "N n"], t: Float[ArrayLike, "N m"]
) -> Float[Array, ""]:
    """Eq. 6: sum over samples and outputs of ``(t - y)^2``.

    Args:
        params: MLPParams.
        x: (N, n_in) inputs; t: (N, n_out) targets (bipolar range).

    Returns:
        () float64.
    """
    return jnp.sum((t - mlp_forward(params, x)) ** 2)


def backprop_step(
    params: MLPParams,
    velocity: MLPParams,
    x: ArrayLike,
    t: ArrayLike,
    *,
    learning_rate: Float[ArrayLike, ""] | float = 0.1,
    momentum: Float[ArrayLike, ""] | float = 0.3,
) -> tuple[MLPParams, MLPParams, Array]:
    """One batch back-propagation epoch with momentum.

    ``delta_out = (t - y) f'(y)``, ``delta_hid = (delta_out W2[:, :H]) f'(h)`` with
    ``f'(a) = (1 + f)(1 - f) / 2``; ``dW = lr * sum_batch delta^T [input, 1] + momentum * dW_prev``.

    Args:
        params, velocity: current weights and the previous update (zeros at the start).
        x: (N, n_in), t: (N, n_out).
        learning_rate, momentum: the papers' 0.1 and 0.3.

    Returns:
        (new params, this update, SSE of the params before the update).
    """
    h, y = _forward(params, x)
    err = t - y
    d_out = err * 0.5 * (1.0 + y) * (1.0 - y)
    n_h = params.W1.shape[0]
    d_hid = (d_out @ params.W2[:, :n_h]) * 0.5 * (1.0 + h) * (1.0 - h)
    g2 = d_out.T @ _with_bias(h)
    g1 = d_hid.T @ _with_bias(x)
    v1 = learning_rate * g1 + momentum * velocity.W1
    v2 = learning_rate * g2 + momentum * velocity.W2
    new = MLPParams(W1=params.W1 + v1, W2=params.W2 + v2)
    return new, MLPParams(W1=v1, W2=v2), jnp.sum(err * err)


def _check_data(params: MLPParams, x, t):
    x = jnp.asarray(x, jnp.float64)
    t = jnp.asarray(t, jnp.float64)
    if t.ndim == 1:
        t = t[:, None]
    if x.ndim != 2 or x.shape[1] + 1 != params.W1.shape[1]:
        raise InputError(f"inputs must be (N, {params.W1.shape[1] - 1}), got {x.shape}")
    if t.shape != (x.shape[0], params.W2.shape[0]):
        raise InputError(f"targets must be ({x.shape[0]}, {params.W2.shape[0]}), got {t.shape}")
    return x, t


def train_backprop(
    params: MLPParams,
    x: Float[ArrayLike, "N n"],
    t: Float[ArrayLike, "N m"] | Float[ArrayLike, " N"],
    *,
    learning_rate: Float[ArrayLike, ""] | float = 0.1,
    momentum: Float[ArrayLike, ""] | float = 0.3,
    tolerance: Float[ArrayLike, ""] | float = 0.001,
    max_epochs: int = 20000,
) -> TrainResult:
    """Batch back-propagation with momentum until SSE <= tolerance or ``max_epochs`` updates.

    One jitted ``lax.while_loop``; the SSE of every epoch goes into a fixed-size buffer.
    A net that does not reach the tolerance comes back with ``converged=False`` (and the
    weights after ``max_epochs`` updates), never an exception.

    Args:
        params: initial weights (``init_mlp``).
        x: (N, n_in) scaled inputs; t: (N, n_out) or (N,) scaled targets.
        learning_rate, momentum: 0.1 and 0.3 in both papers.
        tolerance: SSE stopping value (000: 0.01 text / 0.0005 table; 001: 0.001).
        max_epochs: most updates; also the history buffer's length (static).

    Returns:
        TrainResult. jit (max_epochs static) / vmap over initial weights.
    """
    x, t = _check_data(params, x, t)
    return _train_backprop(params, x, t, learning_rate, momentum, tolerance, int(max_epochs))


@eqx.filter_jit
def _train_backprop(params, x, t, learning_rate, momentum, tolerance, max_epochs):
    hist0 = jnp.full(max_epochs + 1, jnp.nan)
    zero = jax.tree_util.tree_map(jnp.zeros_like, params)
    e0 = sse(params, x, t)

    def cond(s):
        _, _, e, err, _ = s
        return (err > tolerance) & (e < max_epochs)

    def body(s):
        p, v, e, _, hist = s
        p, v, _ = backprop_step(p, v, x, t, learning_rate=learning_rate, momentum=momentum)
        err = sse(p, x, t)
        return p, v, e + 1, err, hist.at[e + 1].set(err)

    init = (params, zero, jnp.int32(0), e0, hist0.at[0].set(e0))
    p, _, e, err, hist = lax.while_loop(cond, body, init)
    return TrainResult(params=p, sse_history=hist, epochs=e, converged=err <= tolerance, sse=err)


def train_lm(
    params: MLPParams,
    x: Float[ArrayLike, "N n"],
    t: Float[ArrayLike, "N m"] | Float[ArrayLike, " N"],
    *,
    tolerance: Float[ArrayLike, ""] | float = 0.001,
    max_steps: int = 500,
) -> TrainResult:
    """The same net trained by optimistix's Levenberg-Marquardt on the residuals ``t - y``.

    optimistix's ``LevenbergMarquardt`` steps (its ``init`` / ``step`` / ``terminate``) in
    one jitted ``lax.while_loop`` that also stops, as the papers' training does, once the
    SSE (eq. 6) of the last accepted weights is <= ``tolerance``.

    Args:
        params: initial weights (``init_mlp``).
        x: (N, n_in), t: (N, n_out) or (N,), scaled.
        tolerance: SSE target.
        max_steps: most LM steps; also the history buffer's length (static).

    Returns:
        TrainResult; ``sse_history[k]`` is the SSE after k LM steps (NaN after the last),
        ``epochs`` the LM steps taken. jit.
    """
    x, t = _check_data(params, x, t)
    return _train_lm(params, x, t, tolerance, int(max_steps))


@eqx.filter_jit
def _train_lm(params, x, t, tolerance, max_steps):
    def fn(p, _):
        return (t - mlp_forward(p, x)).reshape(-1), None

    solver = optx.LevenbergMarquardt(rtol=1e-12, atol=1e-12)
    tags = frozenset()
    fn = eqx.filter_closure_convert(fn, params, None)  # as optimistix's own loop does
    f_struct = jax.ShapeDtypeStruct((t.size,), jnp.float64)
    dyn0, static = eqx.partition(
        solver.init(fn, params, None, {}, f_struct, None, tags), eqx.is_array
    )
    e0 = sse(params, x, t)

    def cond(s):
        _, _, k, err, done, _ = s
        return (err > tolerance) & (k < max_steps) & ~done

    def body(s):
        p, dyn, k, _, _, hist = s
        state = eqx.combine(dyn, static)
        p, state, _ = solver.step(fn, p, None, {}, state, tags)
        done, _ = solver.terminate(fn, p, None, {}, state, tags)
        err = sse(p, x, t)
        dyn, _ = eqx.partition(state, eqx.is_array)
        return p, dyn, k + 1, err, done, hist.at[k + 1].set(err)

    hist0 = jnp.full(max_steps + 1, jnp.nan).at[0].set(e0)
    init = (params, dyn0, jnp.int32(0), e0, jnp.array(False), hist0)
    p, _, k, err, _, hist = lax.while_loop(cond, body, init)
    return TrainResult(params=p, sse_history=hist, epochs=k, converged=err <= tolerance, sse=err)
