"""Hand-eye observability: the directions the images and robot poses leave free.

The Jacobian of the chain residuals at the seed, columns scaled to unit norm: directions
whose relative singular value is below ``rank_rtol`` are unobservable from images and poses
alone (planar / SCARA motion: rotations about one axis leave the translation along it free).
A target height or touch-off measurement may resolve them; otherwise the calibration is
refused with the measurement to supply.
"""

import jax.numpy as jnp
import numpy as np

from ..errors import InputError
from ._handeye_chain import _jacobian
from ._handeye_frames import _FRAMES

_MEASUREMENT_HELP = {
    "eye-in-hand": (
        "add one measurement: the height of the target's origin in the robot base frame"
        " (--target-height M), or a touch-off point (--touch-off TX TY TZ BX BY BZ: a point"
        " in the target frame and where the robot touched it in the base frame, m)"
    ),
    "eye-to-hand": (
        "add one measurement: the target origin's offset along the flange's z axis"
        " (--target-height M), or a touch-off point (--touch-off TX TY TZ FX FY FZ: a point"
        " in the target frame and its position in the flange frame, m)"
    ),
}
_MEASUREMENT_KEYS = ("target_height_m", "touch_off")


def _param_names(mode: str, n_intr: int) -> list[str]:
    nH, nG = _FRAMES[mode][:2]
    names = []
    for T in (nH, nG):
        names += [f"rotation about {a} of {T}" for a in "xyz"]
        names += [f"translation {a} of {T}" for a in "xyz"]
    labels = ["fx", "fy", "cx", "cy"] + [f"distortion {i}" for i in range(n_intr - 4)]
    return names + [f"intrinsic {lab}" for lab in labels]


def _null_directions(J: np.ndarray, rtol: float):
    """(relative singular values, [(direction in parameters, scaled direction)]) of the
    column-scaled Jacobian below ``rtol``."""
    norms = np.linalg.norm(J, axis=0)
    norms = np.where(norms > 0, norms, 1.0)
    _, s, Vt = np.linalg.svd(J / norms, full_matrices=False)
    rel = s / s[0]
    null = [(Vt[i] / norms, Vt[i]) for i in range(len(s)) if rel[i] < rtol]
    return rel, null


def _describe(direction: np.ndarray, scaled: np.ndarray, names: list[str], rel: float) -> dict:
    big = np.flatnonzero(np.abs(scaled) >= 0.2 * np.abs(scaled).max())
    big = big[np.argsort(-np.abs(scaled[big]))]
    d = direction / np.abs(direction[big[0]])
    parts = [names[i] for i in big]
    if len(parts) == 1:
        text = f"{parts[0]} is not constrained"
    elif len(parts) == 2:
        text = f"{parts[0]} trades with {parts[1]}"
    else:
        text = f"{', '.join(parts[:-1])} and {parts[-1]} trade with one another"

    def unit(name):
        return "px" if "intrinsic" in name else "m" if "translation" in name else "rad"

    return {
        "description": text,
        "components": {f"{names[i]} ({unit(names[i])})": float(d[i]) for i in big},
        "relative_singular_value": float(rel),
    }


def _check_observability(
    d: dict, y0, *, mode: str, lensmodel: str, rank_rtol: float, measurements: dict
) -> tuple[np.ndarray, list[dict]]:
    """(relative singular values at the seed, the unobservable directions described).

    Each direction the images and poses leave free carries ``resolved_by``: the
    measurements that fix it.

    Raises:
        InputError: when a direction stays free with the measurements given (naming it and
            the measurement to supply).
    """
    names = _param_names(mode, d["intr0"].shape[0])
    bare = {**d, "h_on": jnp.float64(0.0), "t_on": jnp.float64(0.0)}  # images and poses only
    J = np.asarray(_jacobian(y0, bare, lensmodel))
    rel, null = _null_directions(J, rank_rtol)
    unobservable = [
        _describe(v, vs, names, r) for (v, vs), r in zip(null, rel[rel < rank_rtol], strict=True)
    ]
    if not null:
        return rel, unobservable
    J2 = np.asarray(_jacobian(y0, d, lensmodel))
    _, still = _null_directions(J2, rank_rtol)
    if still:
        what = "; ".join(_describe(v, vs, names, 0.0)["description"] for v, vs in still)
        if measurements:
            raise InputError(
                f"the views cannot determine the hand-eye transform even with the measurement"
                f" given ({what}); move the robot about more than one rotation axis, or "
                + _MEASUREMENT_HELP[mode]
            )
        raise InputError(
            f"the views cannot determine the hand-eye transform ({what}): every rotation of"
            " the robot is about one axis, as with planar or SCARA motion; "
            + _MEASUREMENT_HELP[mode]
        )
    for u in unobservable:
        u["resolved_by"] = [k for k in _MEASUREMENT_KEYS if k in measurements]
    return rel, unobservable
