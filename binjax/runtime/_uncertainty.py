"""A pick's uncertainty from the bundle's sigma map (numpy): interpolation.

The map (written by ``binjax joint``, ``binjax.joint.RigChain.sigma_map``) holds the
base-frame covariance of a picked point at the nodes of a regular grid over a box:
``lo`` (3,), ``hi`` (3,) (m) and ``cov`` (nx, ny, nz, 3, 3) (m^2), nodes at
``linspace(lo[a], hi[a], n_a)``. Between nodes it is interpolated trilinearly (a convex
combination of covariances is a covariance). ``binjax.runtime._bundle`` checks the map.
"""

import numpy as np


def pick_covariance(m: dict, p_base_m) -> np.ndarray:
    """(3, 3) covariance (m^2, base frame) of a pick at ``p_base_m`` ((3,), m), trilinear in
    the map's grid; points outside the map are clamped to its faces."""
    lo, hi, C = m["lo"], m["hi"], m["cov"]
    n = np.array(C.shape[:3])
    s = np.clip((np.asarray(p_base_m, np.float64) - lo) / (hi - lo), 0.0, 1.0) * (n - 1)
    i0 = np.minimum(np.floor(s).astype(int), n - 2)
    f = s - i0
    out = np.zeros((3, 3))
    for corner in np.ndindex(2, 2, 2):
        c = np.array(corner)
        w = np.prod(np.where(c == 1, f, 1.0 - f))
        out += w * C[tuple(i0 + c)]
    return out


def pick_sigma_mm(m: dict, p_base_m) -> float:
    """The pick's worst-direction 1-sigma (mm): sqrt of the largest eigenvalue of
    ``pick_covariance``."""
    return 1e3 * float(np.sqrt(max(np.linalg.eigvalsh(pick_covariance(m, p_base_m))[-1], 0.0)))
