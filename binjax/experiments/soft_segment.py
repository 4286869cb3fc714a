"""Differentiable segmentation where it pays: the ATOT rule's parameters tuned by gradient.

What: papers 000 / 001 segment the topmost block with one fixed rule: resize the pair to
128 x 96, a 5 x 5 Gaussian (sigma 1 px), ``T = min`` (000; 001: max) of the two images'
ATOT levels, object where ``gray > T``. binjax's smooth twins (``binjax.segment``:
``soft_atot_level``, ``soft_binarise``, ``gaussian_blur`` with a JAX sigma) make that rule
differentiable. Here three of its parameters are tuned by gradient on TRAINING bins; the tuned
rule, hardened, is compared with the paper's fixed rule and with Otsu on HELD-OUT bins (other
PRNG keys).

Tuned parameters (and why):

- ``a``, ``b``: an affine correction of the level, ``T = a * ATOT + b`` (gray levels). ATOT
  is a fixed statistic of the histogram (``sum_g g ln counts(g) / 256``), not a level fitted
  to any object; whether a rescaled and shifted ATOT separates the topmost block better is
  what the experiment asks. Internally ``T = a (ATOT - m) + m + c`` with ``m`` the mean
  training ATOT (so ``a`` and ``c`` are not correlated); ``b = c + m (1 - a)`` is reported.
- ``sigma`` (px): the Gaussian pre-filter's width, inside the paper's 5 x 5 support (the
  kernel size fixed; ``sigma`` sets the taps' weights: ``binjax.segment.gaussian_blur``
  given a JAX sigma, whose taps are ``gaussian_taps``). It enters both the level (through
  the blurred image's histogram) and the pixels binarised.
- Not tuned: the temperatures. ``soft_binarise``'s tau is annealed from ``tau_start`` to
  ``tau_end`` gray levels over the steps, an optimisation device only (the hardened rule has
  none); the soft histogram's tau is fixed at ``hist_temperature`` (0.05, binjax's default:
  the soft ATOT is then within about 0.01 gray level of the hard one).

Loss: ``1 - soft IoU`` between ``soft_binarise(gaussian_blur(img; sigma), T)`` and the true
mask, per image (left and right), averaged over the training bins. Soft IoU = ``sum p y /
(sum p + sum y - sum p y)``. Optimiser: Adam written in jnp (optax is not a dependency),
``steps`` steps on ``theta = (a, c / 10, ln sigma)``, the gradient through the soft
threshold, the soft ATOT level and the blur's taps.

Data: bins rendered by ``binjax.synth`` as the Hema experiments render them: the eye-in-hand
70 mm rig (``rig("stereo70")``) looking down, camera 0 at a height uniform in
``height_m`` (m) above the bin floor, ``random_pile`` of ``n_objects`` identical
60 x 40 x 25 mm wooden blocks (``layout``), light preset ``light``; rendered at
``640 image_scale x 480 image_scale`` and resized to 128 x 96 (``resize_area``, the papers'
INTER_AREA step).

Readings:

- Target mask: the topmost block's visible pixels in each image (both cameras), block-
  averaged to 128 x 96 (a pixel is object when more than half its block is): the
  Acclimatized TOP OBJECT Threshold aims at the topmost object (the papers: "the topmost
  (unoccluded) object is assumed the brightest"), and the Hema experiments score it against
  that truth. Blocks tied for topmost (``binjax.synth.topmost_ids``: highest points within
  1 mm) are all target: a threshold cannot prefer one of two equally high identical blocks.
- The paper's rule: ``binjax.depth.preprocess`` with the ``"cobra"`` preset (resize,
  5 x 5 Gaussian sigma 1 px on every pixel, rounded to uint8), ``atot_threshold`` with
  ``combine``, ``binarise``. Otsu: ``otsu_threshold`` of the same images, same combine.
  The tuned rule hardened: ``gaussian_blur(small; sigma)`` (sigma a JAX value, so
  ``gaussian_taps``' taps), rounded to uint8 as the paper's filter is, ``T = a *
  combine(atot_level(left), atot_level(right)) + b``, ``binarise``. At ``(a, b, sigma) =
  (1, 0, 1)`` it is the paper's rule, mask for mask.
- Scores: per bin, the mean of the two images' IoUs (0 when mask and truth are both empty);
  mean over held-out bins with a t interval (95 %); the paired difference tuned - paper with
  its t interval. Also the IoU of the largest 8-connected blob (``largest_blob``), the
  region the papers' pipeline goes on with.
- Soft ATOT: ``binjax.segment.soft_atot_level_windowed``, ``soft_atot_level`` evaluated on
  a window of levels about each pixel (the dropped terms are below ``exp(-36)``; equal to
  it to rounding), with 256 / (2 K + 1) times fewer terms (51x at tau 0.05).
"""

import dataclasses
import functools
import math
import time

import jax
import jax.numpy as jnp
import matplotlib
import numpy as np
from scipy import stats
from tqdm import tqdm

from ..depth import hema_config, preprocess
from ..errors import InputError
from ..segment import (
    atot_level,
    atot_threshold,
    binarise,
    combine_levels,
    gaussian_blur,
    largest_blob,
    otsu_threshold,
    resize_area,
    soft_atot_level_windowed,
    soft_binarise,
    to_gray_levels,
)
from ..synth import random_pile, render_stereo, rig, scale_rig, topmost_ids, view_pose
from ._report import ExperimentResult, metric, table_md
from ._stats import mean_ci

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

NAME = "soft-segment"
B_SCALE = 10.0  # theta[1] = c / B_SCALE: Adam's steps of about lr in every coordinate
METHODS = ("paper", "otsu", "tuned", "tuned_ab")
METHOD_TEXT = {
    "paper": "paper's rule (ATOT, 5 x 5 Gaussian sigma 1 px)",
    "otsu": "Otsu (same filter)",
    "tuned": "tuned (a ATOT + b, tuned sigma), hardened",
    "tuned_ab": "ablation: tuned a, b at the paper's sigma",
}
# Claims (module CLAIMS), checked by tests/test_soft_segment.py on QUICK (key 0):
# - gradient_exact: jax.grad of the training loss equals float64 central finite differences
#   (relative error of the gradient vector <= GRAD_RTOL) on a small crop;
# - hardening_exact: the hardened rule at the paper's values gives the paper rule's masks
#   (binjax.depth.preprocess + atot_threshold + binarise) on every held-out image;
# - training_loss_down: the tuned parameters' soft loss on the training bins (at the final
#   temperature) is below the paper values';
# - tuned_beats_paper: on the held-out bins, tuned - paper IoU above 0 (the full run: the
#   paired t interval's lower end; under 20 held-out bins: the mean, the interval reported).
GRAD_RTOL = 1e-6
CLAIMS = ("gradient_exact", "hardening_exact", "training_loss_down", "tuned_beats_paper")


@dataclasses.dataclass(frozen=True)
class Config:
    """Settings (units in the names; gray levels 0..255, px of the 128 x 96 image).

    Fields:
        n_train, n_test: training and held-out bins (stereo pairs).
        combine: the pair's level, "min" (paper 000) or "max" (001).
        n_objects, block_size_m, layout, light: the piles (``random_pile``) and the light
            preset (``binjax.synth.LIGHT_PRESETS``), as the Hema experiments' "binjax" world.
        height_m: (min, max) camera-0 height above the bin floor (m), drawn uniformly.
        image_scale: render size relative to 640 x 480 (resized to ``size`` either way).
        size: the working size (width, height) px, the papers' 128 x 96.
        ksize, paper_sigma: the paper's Gaussian (5 x 5, sigma 1 px); ``ksize`` stays fixed.
        steps, learning_rate: Adam on ``(a, c / 10, ln sigma)``.
        tau_start, tau_end: ``soft_binarise``'s temperature (gray levels), annealed
            geometrically over the steps.
        hist_temperature: the soft histogram's tau (gray levels).
        check_size: (width, height) px of the gradient check's crop; check_step the finite
            differences' relative step.
    """

    n_train: int = 24
    n_test: int = 48
    combine: str = "min"
    n_objects: int = 6
    block_size_m: tuple = ((0.060, 0.060), (0.040, 0.040), (0.025, 0.025))
    layout: str = "pile"
    light: str = "default"
    height_m: tuple[float, float] = (0.40, 0.50)
    image_scale: float = 1.0
    size: tuple[int, int] = (128, 96)
    ksize: int = 5
    paper_sigma: float = 1.0
    steps: int = 300
    learning_rate: float = 0.02
    tau_start: float = 8.0
    tau_end: float = 0.5
    hist_temperature: float = 0.05
    check_size: tuple[int, int] = (40, 30)
    check_step: float = 1e-6


QUICK = Config(n_train=4, n_test=8, steps=150)


def check_config(cfg: Config) -> None:
    """Raise InputError (before anything is rendered) for settings that cannot run."""
    if cfg.n_train < 1 or cfg.n_test < 2:
        raise InputError("n_train >= 1 and n_test >= 2 bins are needed (an interval needs 2)")
    if cfg.combine not in ("min", "max"):
        raise InputError(f"combine must be 'min' (000) or 'max' (001), got {cfg.combine!r}")
    if cfg.ksize < 3 or cfg.ksize % 2 == 0:
        raise InputError(f"ksize must be odd and >= 3 px, got {cfg.ksize}")
    if not (cfg.paper_sigma > 0 and cfg.tau_start >= cfg.tau_end > 0):
        raise InputError("paper_sigma > 0 and tau_start >= tau_end > 0 are needed")
    if not 0 < cfg.hist_temperature <= 1.0:
        raise InputError(f"hist_temperature must be in (0, 1] gray levels: {cfg.hist_temperature}")
    if cfg.steps < 1 or not cfg.learning_rate > 0:
        raise InputError("steps >= 1 and learning_rate > 0 are needed")
    W, H = round(640 * cfg.image_scale), round(480 * cfg.image_scale)
    if W % cfg.size[0] or H % cfg.size[1]:
        raise InputError(f"the render ({W} x {H}) must be a multiple of size {cfg.size}")


# ------------------------------------------------------------------ the soft rule
def params_from_theta(theta, m: float) -> tuple:
    """Internal ``theta = (a, c / 10, ln sigma)`` -> ``(a, b, sigma)`` of ``T = a ATOT + b``
    (``b = c + m (1 - a)``, ``m`` the centring level, gray levels)."""
    a, c = theta[0], B_SCALE * theta[1]
    return a, c + m * (1.0 - a), jnp.exp(theta[2])


def theta_from_params(a: float, b: float, sigma: float, m: float) -> jnp.ndarray:
    """``(a, b, sigma)`` -> internal ``theta`` (the inverse of ``params_from_theta``)."""
    c = b - m * (1.0 - a)
    return jnp.array([a, c / B_SCALE, math.log(sigma)], jnp.float64)


def soft_pair(params, pair, *, combine: str, ksize: int, tau, hist_temperature: float):
    """Soft masks of one pair: ``soft_binarise(gaussian_blur(img; sigma), a * combine(soft
    ATOT) + b)``, the soft ATOT ``soft_atot_level_windowed``.

    Args:
        params: (a, b, sigma): dimensionless, gray levels, px.
        pair: (2, H, W) gray images (uint8 or float).
        tau: soft_binarise's temperature (gray levels; may be traced).

    Returns:
        (2, H, W) float64 in (0, 1). jit / vmap / grad.
    """
    a, b, sigma = params
    sigma = jnp.asarray(sigma, jnp.float64)  # a JAX value: gaussian_taps, differentiable
    bl = jax.vmap(lambda im: gaussian_blur(im, ksize=ksize, sigma=sigma))(pair)
    lv = jax.vmap(lambda im: soft_atot_level_windowed(im, temperature=hist_temperature))(bl)
    T = a * combine_levels(lv[0], lv[1], combine=combine) + b
    # sigmoid((img - T) / tau) with a traced tau: soft_binarise's temperature is a Python
    # float (one compilation per value), so the image and T are scaled by 1 / tau instead
    return jax.vmap(lambda im: soft_binarise(im / tau, T / tau, temperature=1.0))(bl)


def soft_iou(p, y):
    """Soft IoU ``sum p y / (sum p + sum y - sum p y)`` over the last two axes (float64)."""
    i = jnp.sum(p * y, axis=(-2, -1))
    return i / jnp.maximum(jnp.sum(p, axis=(-2, -1)) + jnp.sum(y, axis=(-2, -1)) - i, 1e-12)


def soft_loss(params, pairs, truth, *, combine: str, ksize: int, tau, hist_temperature: float):
    """``1 - soft IoU`` averaged over the pairs' images.

    Args:
        params: (a, b, sigma). pairs: (n, 2, H, W) gray images. truth: (n, 2, H, W) masks.

    Returns:
        () float64. jit / grad.
    """
    y = jnp.asarray(truth, jnp.float64)
    p = jax.vmap(lambda pr: soft_pair(params, pr, combine=combine, ksize=ksize, tau=tau,
                                      hist_temperature=hist_temperature))(pairs)  # fmt: skip
    return 1.0 - jnp.mean(soft_iou(p, y))


def _theta_loss(theta, tau, m, pairs, truth, *, combine, ksize, hist_temperature):
    return soft_loss(params_from_theta(theta, m), pairs, truth, combine=combine, ksize=ksize,
                     tau=tau, hist_temperature=hist_temperature)  # fmt: skip


_STATIC = ("combine", "ksize", "hist_temperature")
_theta_value_grad = jax.jit(jax.value_and_grad(_theta_loss), static_argnames=_STATIC)
_soft_loss = jax.jit(soft_loss, static_argnames=_STATIC)


# ------------------------------------------------------------------ hard paths
@functools.partial(jax.jit, static_argnames=("combine", "ksize"))
def hard_pair(params, pair, *, combine: str, ksize: int):
    """The tuned rule hardened on one pair: ``gaussian_blur(img; sigma)`` rounded to uint8 gray
    levels (as the paper's filter), ``T = a * combine(atot_level(left), atot_level(right)) +
    b``, ``img > T``.

    Args:
        params: (a, b, sigma). pair: (2, H, W) uint8 resized images.

    Returns:
        (masks (2, H, W) bool, processed (2, H, W) uint8, T () float64 gray level). jit.
    """
    a, b, sigma = params
    sigma = jnp.asarray(sigma, jnp.float64)  # a JAX value: gaussian_taps, as soft_pair
    proc = jax.vmap(lambda im: to_gray_levels(gaussian_blur(im, ksize=ksize, sigma=sigma)))(pair)
    T = a * combine_levels(atot_level(proc[0]), atot_level(proc[1]), combine=combine) + b
    return jax.vmap(lambda im: binarise(im, T))(proc), proc, T


@functools.partial(jax.jit, static_argnames=("pcfg", "size"))
def _prepare(images, top, *, pcfg, size):
    """One rendered pair -> (resized uint8 (2, h, w), truth (2, h, w) bool, the paper's
    processed images (2, h, w) uint8, ATOT and Otsu thresholds (pcfg.combine))."""
    small = jax.vmap(lambda im: resize_area(im, size=size))(images)
    truth = jax.vmap(lambda t: resize_area(t.astype(jnp.float64), size=size) > 0.5)(top)
    proc = jax.vmap(lambda im: preprocess(im, cfg=pcfg))(images)
    t_atot = atot_threshold(proc[0], proc[1], combine=pcfg.combine)
    t_otsu = otsu_threshold(proc[0], proc[1], combine=pcfg.combine)
    return small, truth, proc, t_atot, t_otsu


_blob_masks = jax.jit(jax.vmap(jax.vmap(lambda m: largest_blob(m).mask)))


def paper_config(cfg: Config):
    """The paper's pipeline config (``binjax.depth.hema_config``): the "cobra" preset with
    ``cfg.combine`` and the Gaussian ``ksize`` x ``ksize``, ``paper_sigma``, every pixel."""
    g = {"ksize": cfg.ksize, "sigma": cfg.paper_sigma, "mask": "all"}
    return hema_config({"preset": "cobra", "combine": cfg.combine, "gaussian": g,
                        "resize": list(cfg.size)})  # fmt: skip


def render_bins(key, cfg: Config, n: int, *, desc: str = "render", progress: bool = True):
    """``n`` rendered bins (module docstring's data) with truth and the paper's rule.

    Returns:
        dict of numpy arrays: ``small`` (n, 2, h, w) uint8 resized images; ``truth``
        (n, 2, h, w) bool topmost-block masks; ``paper`` (n, 2, h, w) uint8 the paper's
        processed images; ``t_atot`` / ``t_otsu`` (n,) float64 the pair's thresholds (gray
        levels); ``height_m`` (n,) camera-0 height (m).
    """
    r = rig("stereo70")
    r = r if cfg.image_scale == 1.0 else scale_rig(r, cfg.image_scale)
    pcfg = paper_config(cfg)
    out = {k: [] for k in ("small", "truth", "paper", "t_atot", "t_otsu", "height_m")}
    for k in tqdm(jax.random.split(key, n), desc=desc, unit="bin", disable=not progress):
        kp, kh, kr = jax.random.split(k, 3)
        scene = random_pile(kp, n_objects=cfg.n_objects, block_size_m=cfg.block_size_m,
                            layout=cfg.layout)  # fmt: skip
        h = float(jax.random.uniform(kh, (), minval=cfg.height_m[0], maxval=cfg.height_m[1]))
        frame = render_stereo(kr, scene, r, T_base_mount=view_pose(r, height_m=h),
                              light=cfg.light, depth=False)  # fmt: skip
        ids = np.flatnonzero(topmost_ids(scene)) + 1
        top = jnp.asarray(np.isin(np.asarray(frame.mask), ids))
        vals = _prepare(frame.images, top, pcfg=pcfg, size=tuple(cfg.size))
        for name, v in zip(("small", "truth", "paper", "t_atot", "t_otsu"), vals, strict=True):
            out[name].append(np.asarray(v))
        out["height_m"].append(h)
    return {k: np.stack(v) if k != "height_m" else np.asarray(v) for k, v in out.items()}


# ------------------------------------------------------------------ training, checks
def anneal(cfg: Config) -> np.ndarray:
    """(steps,) soft_binarise temperatures, geometric from tau_start to tau_end."""
    s = np.linspace(0.0, 1.0, cfg.steps) if cfg.steps > 1 else np.ones(1)
    return cfg.tau_start * (cfg.tau_end / cfg.tau_start) ** s


def train(cfg: Config, data: dict, *, progress: bool = True) -> dict:
    """Adam (jnp) on the training bins from the paper's values; returns the tuned ``params``
    (a, b, sigma), the centring level ``m``, the loss per step and its temperatures."""
    m = float(np.mean(data["t_atot"]))
    theta = theta_from_params(1.0, 0.0, cfg.paper_sigma, m)
    pairs, truth = jnp.asarray(data["small"]), jnp.asarray(data["truth"])
    mom, var = jnp.zeros(3), jnp.zeros(3)
    b1, b2, eps = 0.9, 0.999, 1e-8
    taus, curve = anneal(cfg), []
    kw = dict(combine=cfg.combine, ksize=cfg.ksize, hist_temperature=cfg.hist_temperature)
    for t in tqdm(range(cfg.steps), desc="tune (Adam)", unit="step", disable=not progress):
        val, g = _theta_value_grad(theta, jnp.float64(taus[t]), m, pairs, truth, **kw)
        mom = b1 * mom + (1 - b1) * g
        var = b2 * var + (1 - b2) * g * g
        step = mom / (1 - b1 ** (t + 1)) / (jnp.sqrt(var / (1 - b2 ** (t + 1))) + eps)
        theta = theta - cfg.learning_rate * step
        curve.append(float(val))
    a, b, sigma = (float(v) for v in params_from_theta(theta, m))
    return {"params": (a, b, sigma), "m": m, "curve": curve, "taus": taus.tolist()}


def gradient_check(cfg: Config, pair, truth, *, params=(1.05, 2.0, 1.15), tau: float = 2.0):
    """``jax.grad`` of the soft loss in (a, b, sigma) vs float64 central differences on a
    ``check_size`` crop of one pair (about the left truth's centroid, the same window in
    both images), at ``params`` and soft_binarise temperature ``tau``.

    Returns:
        {"grad", "finite_differences", "rel_error" (||g - fd|| / ||g||), "component_rel_error",
        "params", "tau", "crop" (x0, y0, w, h)}.
    """
    w, h = cfg.check_size
    H, W = pair.shape[1:]
    ys, xs = np.nonzero(truth[0])
    cx, cy = (xs.mean(), ys.mean()) if len(xs) else (W / 2, H / 2)
    x0 = int(np.clip(round(cx - w / 2), 0, W - w))
    y0 = int(np.clip(round(cy - h / 2), 0, H - h))
    p = jnp.asarray(pair[None, :, y0 : y0 + h, x0 : x0 + w])
    y = jnp.asarray(truth[None, :, y0 : y0 + h, x0 : x0 + w])
    kw = dict(combine=cfg.combine, ksize=cfg.ksize, tau=tau, hist_temperature=cfg.hist_temperature)

    def f(q):
        return soft_loss((q[0], q[1], q[2]), p, y, **kw)

    q0 = jnp.asarray(params, jnp.float64)
    g = np.asarray(jax.jit(jax.grad(f))(q0))
    fj = jax.jit(f)
    fd = np.zeros(3)
    for i in range(3):
        d = cfg.check_step * max(1.0, abs(float(q0[i])))
        e = jnp.zeros(3).at[i].set(d)
        fd[i] = (float(fj(q0 + e)) - float(fj(q0 - e))) / (2 * d)
    rel = float(np.linalg.norm(g - fd) / max(np.linalg.norm(g), 1e-300))
    comp = (np.abs(g - fd) / np.maximum(np.abs(g), 1e-300)).tolist()
    return {"grad": g.tolist(), "finite_differences": fd.tolist(), "rel_error": rel,
            "component_rel_error": comp, "params": list(params), "tau": tau,
            "crop": [x0, y0, w, h]}  # fmt: skip


# ------------------------------------------------------------------ evaluation
def iou(a, b) -> np.ndarray:
    """IoU of bool masks over the last two axes (0 where both are empty), numpy float64."""
    a, b = np.asarray(a, bool), np.asarray(b, bool)
    inter = np.sum(a & b, axis=(-2, -1))
    union = np.sum(a | b, axis=(-2, -1))
    return np.where(union > 0, inter / np.maximum(union, 1), 0.0)


def masks(cfg: Config, data: dict, tuned: tuple) -> dict:
    """Every method's hard masks (n, 2, h, w) bool on ``data``, their thresholds (n,), and
    the hardened rule at the paper's values (``"at_paper_values"``, for the exactness check)."""
    n = len(data["small"])
    out = {"paper": data["paper"] > data["t_atot"][:, None, None, None],
           "otsu": data["paper"] > data["t_otsu"][:, None, None, None]}  # fmt: skip
    T = {"paper": data["t_atot"], "otsu": data["t_otsu"]}
    runs = {"tuned": tuned, "tuned_ab": (tuned[0], tuned[1], cfg.paper_sigma),
            "at_paper_values": (1.0, 0.0, cfg.paper_sigma)}  # fmt: skip
    for name, prm in runs.items():
        res = [hard_pair(tuple(jnp.float64(v) for v in prm), jnp.asarray(data["small"][i]),
                         combine=cfg.combine, ksize=cfg.ksize) for i in range(n)]  # fmt: skip
        out[name] = np.stack([np.asarray(r[0]) for r in res])
        T[name] = np.array([float(r[2]) for r in res])
        if name == "at_paper_values":
            out["at_paper_values_processed"] = np.stack([np.asarray(r[1]) for r in res])
    return {"masks": out, "T": T}


def interval(x) -> dict:
    """Mean and 95 % t interval over bins: {"mean", "lo", "hi", "n"}."""
    x = np.asarray(x, float)
    z = float(stats.t.ppf(0.975, x.size - 1)) if x.size > 1 else 0.0
    mean, lo, hi = mean_ci(x, z=z)
    return {"mean": mean, "lo": lo, "hi": hi, "n": int(x.size)}


def score(cfg: Config, data: dict, tuned: tuple) -> dict:
    """Per-bin IoU (mean over the pair's two images) of every method and of its largest
    blob, the summaries, the paired differences and the exactness check."""
    mk = masks(cfg, data, tuned)
    mm, truth = mk["masks"], data["truth"]
    per_bin = {k: iou(mm[k], truth).mean(axis=1) for k in METHODS}
    blob = {k: iou(np.asarray(_blob_masks(jnp.asarray(mm[k]))), truth).mean(axis=1)
            for k in METHODS}  # fmt: skip
    same_masks = bool(np.array_equal(mm["at_paper_values"], mm["paper"]))
    same_images = bool(np.array_equal(mm["at_paper_values_processed"], data["paper"]))
    same_T = bool(np.array_equal(mk["T"]["at_paper_values"], data["t_atot"]))
    return {
        "per_bin": {k: v.tolist() for k, v in per_bin.items()},
        "blob_per_bin": {k: v.tolist() for k, v in blob.items()},
        "summary": {k: interval(v) for k, v in per_bin.items()},
        "blob_summary": {k: interval(v) for k, v in blob.items()},
        "tuned_minus_paper": interval(per_bin["tuned"] - per_bin["paper"]),
        "tuned_minus_otsu": interval(per_bin["tuned"] - per_bin["otsu"]),
        "blob_tuned_minus_paper": interval(blob["tuned"] - blob["paper"]),
        "wins": int(np.sum(per_bin["tuned"] > per_bin["paper"])),
        "losses": int(np.sum(per_bin["tuned"] < per_bin["paper"])),
        "thresholds": {k: np.asarray(v).tolist() for k, v in mk["T"].items()},
        "at_paper_values": {"same_masks": same_masks, "same_images": same_images,
                            "same_T": same_T,
                            "iou_paper": per_bin["paper"].tolist(),
                            "iou_at_paper_values":
                                iou(mm["at_paper_values"], truth).mean(axis=1).tolist()},
        "_masks": mm,
    }  # fmt: skip


# ------------------------------------------------------------------ figure, report, run
def figure(test: dict, fit: dict, data: dict):
    """Held-out IoU per bin (paper's rule, Otsu, tuned; bins sorted by the paper's IoU), the
    training loss against the step (with the annealed temperature), and the held-out bin
    where tuning changed the IoU most (truth, paper's and tuned masks)."""
    fig, ax = plt.subplots(1, 3, figsize=(16, 4.4))
    pb = {k: np.asarray(v) for k, v in test["per_bin"].items()}
    order = np.argsort(pb["paper"])
    x = np.arange(len(order))
    for k, mk, c in (("paper", "o", "C0"), ("otsu", "^", "C2"), ("tuned", "s", "C3")):
        ax[0].plot(x, pb[k][order], mk, color=c, label=METHOD_TEXT[k].split(" (")[0], ms=5)
    ax[0].vlines(x, pb["paper"][order], pb["tuned"][order], color="0.6", lw=0.8)
    ax[0].set(xlabel="held-out bin (sorted by the paper rule's IoU)",
              ylabel="IoU with the topmost block (pair mean)",
              title="held-out IoU per bin", ylim=(0, 1))  # fmt: skip
    ax[0].legend(fontsize=8)
    ax[1].plot(fit["curve"], color="C3", label="training loss (annealed tau)")
    ax[1].set(xlabel="Adam step", ylabel="1 - soft IoU", title="training loss")
    tw = ax[1].twinx()
    tw.plot(fit["taus"], color="0.5", ls="--", label="tau (gray levels)")
    tw.set(yscale="log", ylabel="soft_binarise tau (gray levels)")
    ax[1].legend(loc="upper right", fontsize=8)
    i = int(np.argmax(np.abs(pb["tuned"] - pb["paper"])))
    mm = test["_masks"]
    ax[2].imshow(data["small"][i, 0], cmap="gray", vmin=0, vmax=255)
    for m, c in ((data["truth"][i, 0], "lime"), (mm["paper"][i, 0], "C0"),
                 (mm["tuned"][i, 0], "C3")):  # fmt: skip
        if np.any(m) and not np.all(m):
            ax[2].contour(m.astype(float), levels=[0.5], colors=c, linewidths=1)
    ax[2].set(title=f"held-out bin {i} (left): truth green, paper blue "
              f"({pb['paper'][i]:.2f}), tuned red ({pb['tuned'][i]:.2f})")  # fmt: skip
    ax[2].title.set_fontsize(8)
    ax[2].set_axis_off()
    fig.tight_layout()
    return fig


def _fmt_ci(s: dict) -> str:
    return f"{s['mean']:.3f} [{s['lo']:.3f}, {s['hi']:.3f}]"


def run(cfg: Config, *, key, progress: bool = True) -> ExperimentResult:
    """Render training and held-out bins, tune (a, b, sigma) on the training bins, score
    every rule on the held-out bins (module docstring), with PRNG ``key`` (deterministic).

    Returns:
        ExperimentResult: markdown (parameters, held-out IoU table with 95 % t intervals,
        paired differences, gradient check, exactness check, claims), figure ``iou_loss``,
        results (config, claims, fit, gradient_check, train / test scores) and metrics
        (``heldout_iou_{paper, otsu, tuned}``, ``heldout_iou_tuned_minus_paper``,
        ``tuned_a``, ``tuned_b``, ``tuned_sigma_px``, ``gradient_rel_error``, ...).
    """
    check_config(cfg)
    t0 = time.perf_counter()
    k_train, k_test = jax.random.split(key)
    train_data = render_bins(k_train, cfg, cfg.n_train, desc="render training bins",
                             progress=progress)  # fmt: skip
    test_data = render_bins(k_test, cfg, cfg.n_test, desc="render held-out bins",
                            progress=progress)  # fmt: skip
    fit = train(cfg, train_data, progress=progress)
    tuned = fit["params"]
    paper = (1.0, 0.0, cfg.paper_sigma)
    kw = dict(combine=cfg.combine, ksize=cfg.ksize, hist_temperature=cfg.hist_temperature)
    pairs, truth = jnp.asarray(train_data["small"]), jnp.asarray(train_data["truth"])
    loss_end = {name: float(_soft_loss(tuple(jnp.float64(v) for v in prm), pairs, truth,
                                       tau=jnp.float64(cfg.tau_end), **kw))
                for name, prm in (("paper", paper), ("tuned", tuned))}  # fmt: skip
    grad = gradient_check(cfg, train_data["small"][0], train_data["truth"][0])
    test = score(cfg, test_data, tuned)
    train_score = score(cfg, train_data, tuned)
    d = test["tuned_minus_paper"]
    full = cfg.n_test >= 20
    hold = {
        "gradient_exact": grad["rel_error"] <= GRAD_RTOL,
        "hardening_exact": all(test["at_paper_values"][k] for k in
                               ("same_masks", "same_images", "same_T")),
        "training_loss_down": loss_end["tuned"] < loss_end["paper"],
        "tuned_beats_paper": (d["lo"] if full else d["mean"]) > 0,
    }  # fmt: skip
    text = {
        "gradient_exact": "jax.grad of the soft loss in (a, b, sigma) equals float64 central"
        f" finite differences to {GRAD_RTOL:g} relative (a {cfg.check_size[0]} x"
        f" {cfg.check_size[1]} px crop)",
        "hardening_exact": "the hardened rule at the paper's values (a = 1, b = 0, sigma ="
        f" {cfg.paper_sigma:g} px) gives the paper rule's processed images, T and masks"
        " (binjax.depth.preprocess + atot_threshold) on every held-out bin",
        "training_loss_down": "the tuned parameters' soft loss on the training bins (tau ="
        f" {cfg.tau_end:g}) is below the paper values'",
        "tuned_beats_paper": "the tuned rule's held-out IoU is above the paper rule's: "
        + ("the paired difference's 95 % t interval excludes 0" if full else
           "the mean paired difference is above 0 (fewer than 20 held-out bins: the"
           " interval is reported, not claimed)"),
    }  # fmt: skip
    claims = {"hold": hold, "text": text}
    s, bs, ts = test["summary"], test["blob_summary"], train_score["summary"]
    rows = [{"rule": METHOD_TEXT[k], "held-out IoU [95 % t]": _fmt_ci(s[k]),
             "largest blob IoU [95 % t]": _fmt_ci(bs[k]),
             "training IoU": f"{ts[k]['mean']:.3f}"} for k in METHODS]  # fmt: skip
    a, b, sg = tuned
    prm = [{"parameters": name, "a": p[0], "b (gray levels)": p[1], "sigma (px)": p[2],
            "T at the mean training ATOT": p[0] * fit["m"] + p[1],
            "training soft loss": loss_end[name]}
           for name, p in (("paper", paper), ("tuned", tuned))]  # fmt: skip
    do = test["tuned_minus_otsu"]
    verdict_line = ("Tuning pays over the paper's rule here (the paired interval excludes 0)"
                    if d["lo"] > 0 else "Tuning helps on average, but the interval includes 0:"
                    " not shown to pay" if d["mean"] > 0 else "Tuning does NOT pay here") + (
                    "; the tuned rule is above Otsu" if do["lo"] > 0 else
                    "; the tuned rule is not distinguishable from Otsu" if do["hi"] >= 0 else
                    "; the tuned rule is below Otsu")  # fmt: skip
    at = test["at_paper_values"]
    same = {k: "equal" if at[k] else "DIFFER" for k in ("same_images", "same_T", "same_masks")}
    elapsed = time.perf_counter() - t0
    md = [
        "## soft segmentation: the ATOT rule tuned by gradient\n",
        f"{cfg.n_train} training and {cfg.n_test} held-out bins (other PRNG keys) rendered by"
        f" binjax.synth: {cfg.n_objects} identical 60 x 40 x 25 mm blocks ({cfg.layout}),"
        f' light "{cfg.light}", camera 0 {1e3 * cfg.height_m[0]:.0f}-'
        f"{1e3 * cfg.height_m[1]:.0f} mm above the floor, rendered at"
        f" {round(640 * cfg.image_scale)} x {round(480 * cfg.image_scale)} and resized to"
        f" {cfg.size[0]} x {cfg.size[1]}. Target: the topmost block's visible pixels in both"
        f" images (ties within 1 mm all count). The pair's level: {cfg.combine} (paper"
        f" {'000' if cfg.combine == 'min' else '001'}). Tuned by {cfg.steps} Adam steps"
        f" (lr {cfg.learning_rate:g}) on 1 - soft IoU, soft_binarise's tau annealed"
        f" {cfg.tau_start:g} -> {cfg.tau_end:g} gray levels, the soft histogram's tau"
        f" {cfg.hist_temperature:g}; the gradient flows through the soft threshold, the soft"
        " ATOT level and the Gaussian's taps. a and b trade off along the training bins'"
        " narrow ATOT range: the level they set at the mean ATOT is the better-determined"
        " number.\n",
        table_md(prm) + "\n",
        table_md(rows) + "\n",
        f"Held-out tuned - paper IoU: {_fmt_ci(d)} (tuned better on {test['wins']}, worse on"
        f" {test['losses']} of {cfg.n_test} bins); largest blob:"
        f" {_fmt_ci(test['blob_tuned_minus_paper'])}; tuned - Otsu:"
        f" {_fmt_ci(test['tuned_minus_otsu'])}. {verdict_line}.\n",
        f"Gradient check ({cfg.check_size[0]} x {cfg.check_size[1]} px crop, (a, b, sigma) ="
        f" {tuple(grad['params'])}, tau {grad['tau']:g}): jax.grad"
        f" {np.round(grad['grad'], 8).tolist()} vs central differences"
        f" {np.round(grad['finite_differences'], 8).tolist()}: relative error"
        f" {grad['rel_error']:.2e}.\n",
        "Hardened rule at the paper's values vs the paper's pipeline on the held-out bins:"
        f" processed images {same['same_images']}, T {same['same_T']}, masks"
        f" {same['same_masks']}.\n",
        f"Wall time {elapsed:.1f} s.\n",
    ]
    verdict = {None: "not run", True: "holds", False: "NOT MET"}
    md.append("Claims:\n\n" + "\n".join(f"- {text[k]}: {verdict[v]}" for k, v in hold.items())
              + "\n")  # fmt: skip
    fig = figure(test, fit, test_data)
    for sc in (test, train_score):
        sc.pop("_masks")
    results = {
        "config": {k: str(v) for k, v in dataclasses.asdict(cfg).items()},
        "claims": claims,
        "fit": {"paper": list(paper), "tuned": list(tuned), "centring_level": fit["m"],
                "loss_curve": fit["curve"], "taus": fit["taus"],
                "training_soft_loss": loss_end},
        "gradient_check": grad, "test": test, "train": train_score,
        "heights_m": {"train": train_data["height_m"].tolist(),
                      "test": test_data["height_m"].tolist()},
        "wall_s": elapsed,
    }  # fmt: skip
    metrics = {f"heldout_iou_{k}": metric(s[k]["mean"], "IoU") for k in METHODS}
    metrics |= {f"heldout_blob_iou_{k}": metric(bs[k]["mean"], "IoU") for k in METHODS}
    metrics |= {
        "heldout_iou_tuned_minus_paper": metric(d["mean"], "IoU"),
        "heldout_iou_tuned_minus_paper_lo": metric(d["lo"], "IoU"),
        "heldout_iou_tuned_minus_paper_hi": metric(d["hi"], "IoU"),
        "tuned_a": metric(a, "ratio", paper=1.0),
        "tuned_b": metric(b, "gray levels", paper=0.0),
        "tuned_sigma_px": metric(sg, "px", paper=cfg.paper_sigma),
        "training_soft_loss_paper": metric(loss_end["paper"], "1 - soft IoU"),
        "training_soft_loss_tuned": metric(loss_end["tuned"], "1 - soft IoU"),
        "gradient_rel_error": metric(grad["rel_error"], "relative"),
    }
    return ExperimentResult(name=NAME, markdown="\n".join(md), figures={"iou_loss": fig},
                            results=results, metrics=metrics)  # fmt: skip
