"""The Hema experiments' depth net: training the papers' 10-H-1 net and its test figures."""

import dataclasses
import time

import jax
import jax.numpy as jnp
import numpy as np

from ...depth import (
    fit_feature_scale,
    init_mlp,
    mlp_forward,
    scale_features,
    target_to_z,
    train_backprop,
    z_to_target,
)
from ._settings import TARGET_RANGE, HemaSettings


@dataclasses.dataclass
class NetResult:
    """A trained depth net and its test figures (numpy; metres)."""

    label: str
    n_hidden: int
    tolerance: float
    params: object
    feature_scale: np.ndarray
    epochs: int
    converged: bool
    sse: float
    sse_history: np.ndarray
    train_time_s: float
    z_pred: np.ndarray
    z_true: np.ndarray
    scaled_err: np.ndarray
    success: np.ndarray
    z_scale: tuple[float, float]

    @property
    def success_rate(self) -> float:
        """Fraction of test samples within the testing tolerance."""
        return float(self.success.mean())

    def predict(self, features) -> np.ndarray:
        """Net depth (m) for raw features (n, n_features)."""
        x = scale_features(jnp.asarray(features), self.feature_scale)
        y = np.asarray(mlp_forward(self.params, x))[..., 0]
        return np.asarray(target_to_z(y, z_scale=self.z_scale, target_range=TARGET_RANGE))


def train_net(key, cfg: HemaSettings, train: list[dict], test: list[dict], *, n_hidden: int,
              tolerance: float, label: str) -> NetResult:  # fmt: skip
    """Train the papers' 10-H-1 net on ``train`` (batch backprop, lr, momentum of cfg) until
    SSE <= ``tolerance`` or ``cfg.max_epochs``; evaluate on ``test``. The reported time is
    the warm training time (a zero-epoch call compiles first)."""
    xtr = np.stack([s["features"] for s in train])
    fs = fit_feature_scale(xtr)
    x = scale_features(jnp.asarray(xtr), fs)
    zs = cfg.z_scale_m
    t = z_to_target(jnp.asarray([s["z"] for s in train]), z_scale=zs, target_range=TARGET_RANGE)
    p0 = init_mlp(key, n_inputs=xtr.shape[1], n_hidden=n_hidden)
    kw = dict(learning_rate=jnp.asarray(cfg.learning_rate), momentum=jnp.asarray(cfg.momentum),
              max_epochs=cfg.max_epochs)  # fmt: skip
    jax.block_until_ready(train_backprop(p0, x, t[:, None], tolerance=jnp.asarray(1e30), **kw))
    t0 = time.perf_counter()
    tr = jax.block_until_ready(train_backprop(p0, x, t[:, None], tolerance=jnp.asarray(tolerance),
                                              **kw))  # fmt: skip
    dt = time.perf_counter() - t0
    epochs = int(tr.epochs)
    xte = np.stack([s["features"] for s in test])
    zt = np.array([s["z"] for s in test])
    y = np.asarray(mlp_forward(tr.params, scale_features(jnp.asarray(xte), fs)))[:, 0]
    tt = np.asarray(z_to_target(jnp.asarray(zt), z_scale=zs, target_range=TARGET_RANGE))
    zp = np.asarray(target_to_z(jnp.asarray(y), z_scale=zs, target_range=TARGET_RANGE))
    err = np.abs(y - tt)
    res = NetResult(
        label=label, n_hidden=n_hidden, tolerance=tolerance, params=tr.params,
        feature_scale=fs, epochs=epochs, converged=bool(tr.converged), sse=float(tr.sse),
        sse_history=np.asarray(tr.sse_history)[: epochs + 1], train_time_s=dt, z_pred=zp,
        z_true=zt, scaled_err=err, success=np.isfinite(err) & (err <= cfg.testing_tolerance),
        z_scale=zs,
    )  # fmt: skip
    return res


def tolerance_mm(cfg: HemaSettings) -> float:
    """The testing tolerance in mm of z: ``tol / (2 * 0.8) * (z_max - z_min)``."""
    z0, z1 = cfg.z_scale_m
    return 1e3 * cfg.testing_tolerance / (2 * TARGET_RANGE) * (z1 - z0)


def score(net: NetResult, samples: list[dict], cfg: HemaSettings) -> dict:
    """The net on a set of samples: ``z_pred``, ``z_true`` (m), ``err_mm`` |z error|,
    ``success`` (within the testing tolerance in the scaled output) and ``rate`` (their
    mean; NaN for no samples)."""
    if not samples:
        e = np.zeros(0)
        return dict(z_pred=e, z_true=e, err_mm=e, success=e.astype(bool), rate=float("nan"))
    zp = net.predict(np.stack([s["features"] for s in samples]))
    zt = np.array([s["z"] for s in samples])
    zs = cfg.z_scale_m
    y = np.asarray(z_to_target(jnp.asarray(zp), z_scale=zs, target_range=TARGET_RANGE))
    t = np.asarray(z_to_target(jnp.asarray(zt), z_scale=zs, target_range=TARGET_RANGE))
    err = np.abs(y - t)
    ok = np.isfinite(err) & (err <= cfg.testing_tolerance)
    return dict(z_pred=zp, z_true=zt, err_mm=1e3 * np.abs(zp - zt), success=ok,
                rate=float(ok.mean()))  # fmt: skip
