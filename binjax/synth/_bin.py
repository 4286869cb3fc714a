"""Bin-picking frame sequences (Hema et al., 000 / 001; 002): a new random pile per frame,
seen from the rig's viewing pose."""

import jax
import numpy as np

from ..errors import InputError
from ._pile import random_pile
from ._render import camera_poses, view_pose
from ._scene import BinSpec, Scene, bin_000, check_cameras


def bin_frames(
    key,
    rig,
    *,
    n_frames: int = 53,
    n_objects: int = 6,
    bin: BinSpec | None = None,
    height_m: float = 0.45,
    height_jitter_m: float = 0.0,
    **pile_options,
) -> list[tuple[Scene, np.ndarray, jax.Array]]:
    """One random pile per frame and the mount pose it is seen from (host-side).

    Frame ``i`` uses ``jax.random.fold_in(key, i)``, split into the pile's key and the
    sensor-noise key, so frames do not depend on how many are drawn.

    Args:
        key: PRNG key.
        rig: a Rig (``rig("stereo70")`` eye-in-hand, or a fixed rig).
        n_frames: frames (>= 1).
        n_objects: boxes per pile (>= 1).
        bin: the bin (default ``bin_000()``).
        height_m: camera 0's height above the bin floor (m), eye-in-hand rigs.
        height_jitter_m: uniform +- jitter of that height per frame (m).
        pile_options: passed to ``random_pile``.

    Returns:
        [(scene, T_base_mount (4, 4) float64 m, noise_key)] per frame. Raises InputError on
        bad counts, objects that do not fit, or a camera inside an object.
    """
    if isinstance(n_frames, bool) or not isinstance(n_frames, int | np.integer) or n_frames < 1:
        raise InputError(f"the number of frames must be an integer >= 1; got {n_frames!r}")
    bin = bin_000() if bin is None else bin
    out = []
    for i in range(n_frames):
        kp, kn, kh = jax.random.split(jax.random.fold_in(key, i), 3)
        scene = random_pile(kp, n_objects=n_objects, bin=bin, **pile_options)
        h = height_m
        if height_jitter_m:
            h = h + float(jax.random.uniform(kh, minval=-1.0, maxval=1.0)) * height_jitter_m
        T = view_pose(rig, bin=bin, height_m=h)
        check_cameras(scene, camera_poses(rig, T))
        out.append((scene, T, kn))
    return out
