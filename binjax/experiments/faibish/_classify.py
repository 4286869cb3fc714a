"""Classifiers, the paper's error rates, the probe and the paper window."""

import jax
import numpy as np

from ...classify import (
    fit_condensed_nn,
    fit_knn,
    fit_lda,
    fit_mlp_classifier,
    fit_perceptron,
    msr_filter,
    predict_knn,
    predict_lda,
    predict_mlp,
    predict_perceptron,
)
from ...errors import InputError
from ...synth import (
    PAPER_LABELS,
    SORT_CLASSES,
    pads_on_object,
    probe_reads,
)
from ._config import Config


def _class_list() -> str:
    return ", ".join(f"{chr(65 + i)} {c}" for i, c in enumerate(SORT_CLASSES))


def _standardiser(X):
    mu, sd = X.mean(axis=0), X.std(axis=0)
    sd = np.where(sd > 0, sd, 1.0)
    return lambda Z: (Z - mu) / sd


def fit_classifiers(cfg: Config, key, X, y) -> dict:
    """Every classifier fitted on the learning set (name -> predict(X) -> labels)."""
    z = _standardiser(X)
    try:
        lda, shrinkage = fit_lda(X, y, shrinkage=None), None
    except InputError:  # singular within-class scatter: too few learning objects per class
        lda, shrinkage = fit_lda(X, y, shrinkage=0.1), 0.1
    nn = fit_knn(z(X), y, k=1)
    cnn = fit_condensed_nn(z(X), y)
    per = fit_perceptron(z(X), y)
    mlp = fit_mlp_classifier(key, z(X), y, n_hidden=cfg.mlp_hidden)
    return {
        "models": {"fisher": lda, "nn": nn, "cnn": cnn, "perceptron": per, "mlp": mlp},
        "predict": {
            "fisher": lambda Z: np.asarray(predict_lda(lda, Z)),
            "nn": lambda Z: np.asarray(predict_knn(nn, z(Z))),
            "cnn": lambda Z: np.asarray(predict_knn(cnn, z(Z))),
            "perceptron": lambda Z: np.asarray(predict_perceptron(per, z(Z))),
            "mlp": lambda Z: np.asarray(predict_mlp(mlp, z(Z))),
        },
        "cnn_kept": int(np.asarray(cnn.X).shape[0]),
        "lda_shrinkage": shrinkage,
    }


def rates(pred, y) -> dict:
    """The paper's two error rates and the 5-class accuracy (an UNKNOWN label is a miss)."""
    paper = np.isin(y, PAPER_LABELS)
    called_paper = np.isin(pred, PAPER_LABELS)
    return {
        "paper_missed_rate": float(np.mean(~called_paper[paper])) if paper.any() else np.nan,
        "nonpaper_as_paper_rate": float(np.mean(called_paper[~paper]))
        if (~paper).any()
        else np.nan,
        "accuracy": float(np.mean(pred == y)),
        "n_paper": int(paper.sum()),
        "n_nonpaper": int((~paper).sum()),
    }


def probe_objects(cfg: Config, key, objects, obs, idx) -> dict:
    """Probe the objects ``idx`` at their estimated pick points: reads, MSR and plain means."""
    n = len(objects)
    out = {k: np.full(n, np.nan) for k in ("msr", "mean", "true")}
    out["on"] = np.zeros(n, bool)
    keys = jax.random.split(key, max(n, 1))
    for i in idx:
        c, s = np.cos(obs["true_yaw"][i]), np.sin(obs["true_yaw"][i])
        d = obs["positions"]["binjax"][i, :2] - obs["true_p"][i, :2]
        p_obj = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1]])
        on = pads_on_object(p_obj, obs["yaw_error"]["binjax"][i], objects.size_m[i])
        t, v = objects.size_m[i, 2], objects.speed_m_s[i]
        reads = probe_reads(
            keys[i],
            t,
            v,
            on_object=on,
            noise_ns=cfg.probe_noise_ns,
            outlier_p=cfg.probe_outlier_p,
            outlier_ns=cfg.probe_outlier_ns,
        )
        true = t / v * 1e9
        out["on"][i], out["true"][i] = on, true
        out["msr"][i] = float(msr_filter(reads).estimate) if np.isfinite(reads).any() else np.nan
        out["mean"][i] = float(np.mean(reads)) if np.isfinite(reads).all() else np.nan
    return out


def fit_delay_window(delays, paper) -> tuple[float, float]:
    """The paper window (ns) from the learning set's readings: the longest run of paper
    readings (sorted by delay) with no non-paper reading inside, its ends moved halfway to
    the neighbouring non-paper readings (or 10 % out where there is none)."""
    ok = np.isfinite(delays)
    d, p = np.asarray(delays)[ok], np.asarray(paper)[ok]
    if not p.any():
        raise InputError("faibish: no paper object was probed in the learning set")
    o = np.argsort(d)
    d, p = d[o], p[o]
    best, start = (0, 0, 0), None
    for k in range(len(d) + 1):
        if k < len(d) and p[k]:
            start = k if start is None else start
        elif start is not None:
            best = max(best, (k - start, start, k - 1))
            start = None
    _, a, b = best
    lo = 0.5 * (d[a] + d[a - 1]) if a > 0 else 0.9 * d[a]
    hi = 0.5 * (d[b] + d[b + 1]) if b + 1 < len(d) else 1.1 * d[b]
    return float(lo), float(hi)
