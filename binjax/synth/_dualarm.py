"""Paper 002's world: charging cradles and wrapped travel adapters in a bin, under a fixed pair
(``rig("dualarm")``), and the laser meter's reference distances.

Frames (``docs/conventions.md``): base z up; the bin frame at the bin floor centre; each
object's ``obj`` frame at its centre, x along its length, y its width, z its height (the
printed top is the +z face). Metres, radians; host-side piles are deterministic per key.
"""

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from ..errors import InputError
from ._pile import (
    _corners,
    _HeightMap,
    _overlap_interval,
    _R_align_z,
    _resting_normal,
    _rng,
    _Rz,
)
from ._render import camera_poses, view_pose
from ._scene import TEXTURES, BinSpec, Scene, bin_002, make_scene, pad_scene, top_face

# kind: size (length, width, height, m), texture, RGB albedo, specular, shininess, design
DUALARM_OBJECTS = {
    # a charging cradle: matte white plastic, its top printed (``print``)
    "cradle": dict(size_m=(0.070, 0.050, 0.025), texture="print", albedo=(0.86, 0.86, 0.84),
                   specular=0.02, shininess=10.0, design=1),
    # a travel adapter in plastic wrap: white body and label under a glossy, wrinkled film
    "adapter": dict(size_m=(0.045, 0.040, 0.025), texture="film", albedo=(0.90, 0.90, 0.90),
                    specular=1.5, shininess=300.0, design=2),
}  # fmt: skip


def _settle(hm, poses, sizes, size, yaw, c_xy):
    """Drop a box of ``size`` at ``c_xy`` (bin frame) with ``yaw`` onto the pile: (R, t, tilt)
    as ``random_pile`` settles it (resting plane from the hull under it, first contact)."""
    Rz = _Rz(yaw)
    g = np.linspace(-0.5, 0.5, 13)
    gx, gy = np.meshgrid(g * size[0], g * size[1])
    foot = np.stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)], -1) @ Rz.T
    n = _resting_normal(np.column_stack([foot[:, :2], hm.sample(foot[:, :2] + c_xy)]))
    R = _R_align_z(n) @ Rz
    t = np.array([c_xy[0], c_xy[1], 0.0])
    C = _corners(R, t, size)
    drop = -C[:, 2].min()
    for (Rj, tj), sj in zip(poses, sizes, strict=True):
        iv = _overlap_interval(C, _corners(Rj, tj, sj))
        if iv is not None:
            drop = max(drop, iv[1])
    return R, t + [0.0, 0.0, drop], float(np.arccos(np.clip(n[2], -1.0, 1.0)))


def dualarm_pile(
    key,
    *,
    n_objects: int = 12,
    kinds=None,
    bin: BinSpec | None = None,
    overlap: float = 0.6,
    max_tilt_rad: float = 0.6,
    max_top_m: float = 0.052,
    n_slots: int | None = None,
    max_tries: int = 200,
) -> Scene:
    """A bin of paper 002's objects (``DUALARM_OBJECTS``): cradles and adapters, spread across
    the bin and partly covering one another, printed tops up.

    SYNOPSIS
        scene = dualarm_pile(jax.random.key(0), n_objects=12)
        frame = render_stereo(jax.random.key(1), scene, rig("dualarm"), light="ring")

    Each object is dropped and settled as in ``random_pile`` (resting plane from the pile
    beneath, exact first contact, no interpenetration). Its drop point is, with probability
    ``overlap``, beside an object of the bottom layer (centres 0.35-0.75 of the sum of the
    two half-diagonals apart, so it lies partly over it: partial occlusion), else uniform over the
    bin's effective area (not a Gaussian heap). Drops that tilt more than ``max_tilt_rad``,
    leave the walls or put the top face's centre above ``max_top_m`` are retried: at most
    about two layers, so with ``rig("dualarm")`` the tops lie 807-837 mm from camera 0.

    Args:
        key: JAX PRNG key; the same key gives the same pile (host-side numpy draws).
        n_objects: number of objects (>= 1; 002's bins hold 10 or more).
        kinds: a sequence of ``DUALARM_OBJECTS`` names, one per object (default: half
            cradles, half adapters, in random order).
        bin: the bin (default ``bin_002()``: 340 x 260 mm, 320 x 240 mm effective).
        overlap: probability in [0, 1] of a drop beside an earlier object.
        max_tilt_rad: steepest resting tilt kept (rad).
        max_top_m: highest top-face centre above the bin floor (m).
        n_slots: pad to this many slots (invalid extras) so piles stack.
        max_tries: drops tried per object before giving up.

    Returns:
        Scene (float64 poses in the base frame); ``scene.texture`` tells the kinds apart
        (``TEXTURES["print"]`` cradles, ``TEXTURES["film"]`` adapters).

    Raises:
        InputError: bad counts, kinds or options, or a pile that cannot be built.
    """
    if isinstance(n_objects, bool) or not isinstance(n_objects, int | np.integer) or n_objects < 1:
        raise InputError(f"n_objects must be an integer >= 1; got {n_objects!r}")
    if not 0.0 <= overlap <= 1.0:
        raise InputError(f"overlap is a probability in [0, 1]; got {overlap}")
    bin = bin_002() if bin is None else bin
    rng = _rng(key)
    if kinds is None:
        kinds = ["cradle"] * (n_objects // 2) + ["adapter"] * (n_objects - n_objects // 2)
        kinds = [kinds[i] for i in rng.permutation(n_objects)]
    kinds = list(kinds)
    if len(kinds) != n_objects or any(k not in DUALARM_OBJECTS for k in kinds):
        raise InputError(
            f"kinds must name {n_objects} objects of {sorted(DUALARM_OBJECTS)}; got {kinds}"
        )
    inner = np.asarray(bin.inner_m, dtype=float)
    eff = np.asarray(bin.effective_m, dtype=float)
    hm = _HeightMap(inner)
    poses, sizes = [], []
    for k, kind in enumerate(kinds):
        size = np.asarray(DUALARM_OBJECTS[kind]["size_m"], dtype=float)
        half_diag = 0.5 * np.hypot(size[0], size[1])
        for _ in range(max_tries):
            yaw = rng.uniform(-np.pi, np.pi)
            low = [j for j, (R, t) in enumerate(poses) if t[2] < 0.6 * max_top_m]
            if low and rng.uniform() < overlap:
                j = low[int(rng.integers(len(low)))]
                dist = (half_diag + 0.5 * np.hypot(*sizes[j][:2])) * rng.uniform(0.35, 0.75)
                a = rng.uniform(-np.pi, np.pi)
                c_xy = poses[j][1][:2] + dist * np.array([np.cos(a), np.sin(a)])
            else:
                c_xy = rng.uniform(-eff / 2, eff / 2)
            c_xy = np.clip(c_xy, -eff / 2 + size[1] / 2, eff / 2 - size[1] / 2)
            R, t, tilt = _settle(hm, poses, sizes, size, yaw, c_xy)
            if tilt > max_tilt_rad:
                continue
            C = _corners(R, t, size)
            m = 1e-4
            if np.any(np.abs(C[:, 0]) > inner[0] / 2 - m) or np.any(
                np.abs(C[:, 1]) > inner[1] / 2 - m
            ):
                continue
            if (t + R[:, 2] * size[2] / 2)[2] > max_top_m:
                continue
            break
        else:
            raise InputError(
                f"could not place object {k} ({kind}) of {n_objects} in {max_tries} drops;"
                " drop fewer objects or raise max_top_m"
            )
        poses.append((R, t))
        sizes.append(size)
        hm.add_box(R, t, size)

    T = np.zeros((n_objects, 4, 4))
    for i, (R, t) in enumerate(poses):
        T_bin_obj = np.eye(4)
        T_bin_obj[:3, :3], T_bin_obj[:3, 3] = R, t
        T[i] = bin.T @ T_bin_obj
    spec = [DUALARM_OBJECTS[k] for k in kinds]
    albedo = np.array([s["albedo"] for s in spec])
    albedo = albedo * (1.0 + 0.02 * rng.standard_normal((n_objects, 1)))
    tex = np.column_stack(
        [
            [float(s["design"]) for s in spec],  # print design (same product, same print)
            rng.uniform(-0.02, 0.02, n_objects),  # wrinkle phase along u (m)
            rng.uniform(-0.02, 0.02, n_objects),  # wrinkle phase along v (m)
            rng.uniform(0.0, np.pi, n_objects),  # wrinkle direction (rad)
        ]
    )
    scene = make_scene(
        T,
        np.array(sizes),
        bin=bin,
        albedo=np.clip(albedo, 0.0, 1.0),
        texture=[TEXTURES[s["texture"]] for s in spec],
        tex_params=tex,
        specular=[s["specular"] for s in spec],
        shininess=[s["shininess"] for s in spec],
    )
    return scene if n_slots is None else pad_scene(scene, n_slots)


class LaserReading(NamedTuple):
    """Reference distances to each object's top-face centre (paper 002's laser meter).

    Fields (n = the scene's slots; NaN for invalid slots):
        p_base: (n, 3) float64 top-face centres in the base frame (m).
        p_cam0: (n, 3) float64 the same in camera 0's frame (m).
        true_m: (n,) float64 the true distance: z along camera 0's optical axis (m), the
            ``z_s = f b / d`` that 002's stereo gives (a laser beam parallel to the axis).
        range_m: (n,) float64 the Euclidean distance from camera 0's centre (m).
        laser_m: (n,) float64 the laser meter's reading, ``true_m + N(0, sigma_m^2)``.
        valid: (n,) bool, the scene's valid slots.
    """

    p_base: np.ndarray
    p_cam0: np.ndarray
    true_m: np.ndarray
    range_m: np.ndarray
    laser_m: np.ndarray
    valid: np.ndarray


def laser_distances(
    key, scene: Scene, rig, *, T_base_mount=None, sigma_m: float = 0.001
) -> LaserReading:
    """The true camera-0 distance to each object's top-face centre and a noisy laser reading.

    The top face is ``top_face`` (the face whose normal points most upward); its centre is
    the face centre in the object frame mapped to the base frame and to camera 0. The laser
    meter (002: "accurate to 1 mm") adds Gaussian noise of ``sigma_m``, one draw per slot
    from ``key`` (a fixed key gives a fixed reference).

    Args:
        key: PRNG key of the laser noise.
        scene: a (single, concrete) Scene.
        rig: the rig whose camera 0 measures (``rig("dualarm")``).
        T_base_mount: (4, 4) the mount pose (default ``view_pose(rig)``; fixed rigs ignore it).
        sigma_m: the laser's noise, 1 sigma (m, >= 0).

    Returns:
        LaserReading (numpy float64, m).
    """
    if not sigma_m >= 0:
        raise InputError(f"sigma_m must be >= 0 m; got {sigma_m}")
    T_mount = view_pose(rig) if T_base_mount is None or rig.mount == "base" else T_base_mount
    T_base_cam0 = np.asarray(camera_poses(rig, T_mount)[0])
    T = np.asarray(scene.T_base_obj)
    size = np.asarray(scene.size_m)
    f = np.asarray(top_face(scene))
    axis, sign = f // 2, np.where(f % 2 == 0, 1.0, -1.0)
    p_obj = np.zeros((len(f), 3))
    p_obj[np.arange(len(f)), axis] = sign * size[np.arange(len(f)), axis] / 2
    p_base = np.einsum("nij,nj->ni", T[:, :3, :3], p_obj) + T[:, :3, 3]
    R, t = T_base_cam0[:3, :3], T_base_cam0[:3, 3]
    p_cam0 = (p_base - t) @ R
    valid = np.asarray(scene.valid)
    noise = sigma_m * np.asarray(jax.random.normal(key, (len(f),), dtype=jnp.float64))
    nan = np.where(valid, 1.0, np.nan)
    return LaserReading(
        p_base=p_base * nan[:, None],
        p_cam0=p_cam0 * nan[:, None],
        true_m=p_cam0[:, 2] * nan,
        range_m=np.linalg.norm(p_cam0, axis=1) * nan,
        laser_m=(p_cam0[:, 2] + noise) * nan,
        valid=valid,
    )
