"""The Hema experiments' figures (matplotlib, Agg): the papers' Figs. 2 / 3 / 5 and ours."""

import matplotlib
import numpy as np

from ._net import NetResult, tolerance_mm
from ._picks import mean_ci
from ._settings import BINJAX_ROW, METHODS, HemaSettings

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def bin_figure(seg: dict, *, combine: str):
    """The papers' Fig. 2 / 3: the bin before and after segmentation, ATOT vs Otsu."""
    lights = list(seg)
    fig, axes = plt.subplots(len(lights), 5, figsize=(14, 2.3 * len(lights)), squeeze=False)
    for row, light in zip(axes, lights, strict=True):
        ex = seg[light]["example"]
        row[0].imshow(ex["image"], cmap="gray", vmin=0, vmax=255)
        row[0].set_title(f"{light}: left image")
        row[1].imshow(ex["truth"], cmap="gray")
        row[1].set_title("truth: topmost")
        for ax, j in zip(row[2:], range(len(METHODS)), strict=True):
            ax.imshow(ex["masks"][j] if ex["found"][j] else np.zeros_like(ex["truth"]),
                      cmap="gray")  # fmt: skip
            ax.set_title(f"{METHODS[j]} T={ex['T'][j]:.0f}")
        for ax in row:
            ax.set_xticks([])
            ax.set_yticks([])
    fig.suptitle(f"Segmentation of the topmost object (paper ATOT uses {combine})")
    fig.tight_layout()
    return fig


def iou_figure(seg: dict):
    """Mean IoU and right-object rate per light preset and method."""
    lights = list(seg)
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.6))
    x = np.arange(len(lights))
    w = 0.8 / len(METHODS)
    for j, name in enumerate(METHODS):
        axes[0].bar(x + j * w, [seg[li]["iou"][:, j].mean() for li in lights], w, label=name)
        axes[1].bar(x + j * w, [seg[li]["right"][:, j].mean() for li in lights], w, label=name)
    for ax, t in zip(axes, ("mean IoU with the topmost object", "right-object rate"),
                     strict=True):  # fmt: skip
        ax.set_xticks(x + w, lights)
        ax.set_ylim(0, 1)
        ax.set_title(t)
        ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def epoch_figure(nets: list[NetResult], *, paper_epochs: int):
    """The papers' Fig. 5 / 3: sum-squared error vs epoch."""
    fig, ax = plt.subplots(figsize=(6, 3.6))
    for n in nets:
        ax.semilogy(np.arange(len(n.sse_history)), n.sse_history, label=n.label)
        ax.axhline(n.tolerance, ls=":", lw=1, color=ax.lines[-1].get_color())
    ax.axvline(paper_epochs, color="k", ls="--", lw=1, label=f"paper: {paper_epochs} epochs")
    ax.set(xlabel="epoch", ylabel="sum-squared error (eq. 6)", title="error vs epoch")
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def z_figure(net: NetResult, z_stereo: np.ndarray, cfg: HemaSettings):
    """Net and triangulated z against the truth on the test set."""
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    zt = 1e3 * net.z_true
    axes[0].plot(zt, 1e3 * net.z_pred, ".", label="depth net")
    axes[0].plot(zt, 1e3 * z_stereo, "x", label="triangulated centroids")
    lim = [zt.min() - 5, zt.max() + 5]
    axes[0].plot(lim, lim, "k-", lw=0.8)
    axes[0].set(xlabel="true z (mm)", ylabel="estimated z (mm)", title="camera-0 z, test set")
    axes[0].legend(fontsize=8)
    tol = tolerance_mm(cfg)
    e_net = 1e3 * (net.z_pred - net.z_true)
    e_st = 1e3 * (z_stereo - net.z_true)
    bins = np.linspace(-15, 15, 41)
    axes[1].hist(np.clip(e_net, -15, 15), bins, alpha=0.6, label="depth net")
    axes[1].hist(np.clip(e_st[np.isfinite(e_st)], -15, 15), bins, alpha=0.6, label="stereo")
    for s in (-1, 1):
        axes[1].axvline(s * tol, color="k", ls=":", lw=1)
    axes[1].set(xlabel="z error (mm, clipped to +-15)", ylabel="test images",
                title=f"errors (testing tolerance +-{tol:.2f} mm)")  # fmt: skip
    axes[1].legend(fontsize=8)
    fig.tight_layout()
    return fig


def pick_figure(picks: dict, cfg: HemaSettings, *, paper_picked: int):
    """Objects picked per bin for each row (z source, and binjax's own locator), with the
    mean's 95 % interval."""
    fig, ax = plt.subplots(figsize=(7, 3.6))
    n = cfg.n_objects
    w = 0.8 / len(picks)
    for i, (src, pk) in enumerate(picks.items()):
        p = pk["picked"]
        mean, lo, hi = mean_ci(p)
        lo, hi = max(lo, 0.0), min(hi, float(n))
        frac = np.bincount(p, minlength=n + 1)[: n + 1] / max(len(p), 1)
        name = "binjax's own locator" if src == BINJAX_ROW else f"z from {src}"
        ax.bar(np.arange(n + 1) + (i - (len(picks) - 1) / 2) * w, frac, w,
               label=f"{name}: mean {mean:.2f} ({lo:.2f}-{hi:.2f})")  # fmt: skip
    ax.axvline(paper_picked, color="r", ls="--", label=f"paper: {paper_picked} of {n}")
    ax.set(xlabel=f"objects picked of {n}", ylabel="fraction of bins",
           title=f"pick runs, {cfg.n_bins} bins")  # fmt: skip
    ax.set_xticks(np.arange(n + 1))
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig
