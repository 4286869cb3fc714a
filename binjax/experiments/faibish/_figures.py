"""The reproduction's figures."""

import matplotlib
import numpy as np

from ...classify import ALPHA
from ...recycle import difference_image
from ...synth import SORT_CLASSES


def _frame_figure(first):
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    img, om = first["image"], first["objects"]
    fig, ax = plt.subplots(1, 2, figsize=(11, 4.2), gridspec_kw={"width_ratios": [1.6, 1]})
    ax[0].imshow(img, cmap=None if img.ndim == 3 else "gray")  # the render is RGB
    H, W = img.shape[:2]
    rows, cols = om.occupied.shape
    for r in range(rows):
        for c in range(cols):
            x0, y0 = c * W / cols, r * H / rows
            ax[0].add_patch(
                plt.Rectangle(
                    (x0 - 0.5, y0 - 0.5),
                    W / cols,
                    H / rows,
                    fill=False,
                    ec="y" if om.occupied[r, c] else "0.4",
                    lw=1.5 if om.occupied[r, c] else 0.5,
                )
            )
    ax[0].contour(om.labels > 0, levels=[0.5], colors="c", linewidths=0.8)
    for k, (x, y) in enumerate(np.asarray(om.centroids)):
        ax[0].plot(x, y, "r+")
        ax[0].text(x + 5, y, str(k + 1), color="r", fontsize=8)
    ax[0].set_title(f"left image: {om.n} objects, occupied sub-frames yellow")
    ax[0].axis("off")
    d = difference_image(img, first["reference"])
    ax[1].hist(d.ravel(), bins=np.arange(257), log=True, color="0.4")
    lv = np.atleast_1d(np.asarray(om.level, np.float64)).ravel()
    for v in lv[np.isfinite(lv)]:
        ax[1].axvline(v, color="r", lw=1)
    ax[1].set_xlabel("difference to the empty belt (gray levels)")
    ax[1].set_ylabel("pixels")
    ax[1].set_title(f"threshold ({om.rule}) in red")
    fig.tight_layout()
    return fig


def _figure(Z, y, behaviour, pos_err):
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(11, 4.2))
    for c, name in enumerate(SORT_CLASSES):
        m = y == c
        ax[0].scatter(Z[m, 0], Z[m, 1], s=12, label=f"{'ABCDE'[c]} {name}")
    u = behaviour == ALPHA
    ax[0].scatter(
        Z[u, 0], Z[u, 1], s=60, facecolors="none", edgecolors="k", label="cost < 1.2: probed"
    )
    ax[0].set_xlabel("discriminant 1")
    ax[0].set_ylabel("discriminant 2")
    ax[0].set_title("held-out objects in Fisher's space")
    ax[0].legend(fontsize=7)
    for name, e in pos_err.items():
        e = e[np.isfinite(e)]
        ax[1].hist(e, bins=30, histtype="step", label=name)
    ax[1].set_xlabel("position error at the pick (mm)")
    ax[1].set_ylabel("objects")
    ax[1].set_xscale("log")
    ax[1].legend(fontsize=7)
    fig.tight_layout()
    return fig
