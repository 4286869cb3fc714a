"""Random piles: boxes dropped one after another into the bin, each resting on what lies below.

Host-side (numpy + scipy's qhull), deterministic per PRNG key. Each drop:

1. draws the box's edge lengths, yaw and drop point (Gaussian about the bin centre, or
   uniform over the effective area with ``layout="spread"``; clipped to the effective area);
2. takes the orientation from the pile beneath: the upper convex hull of the height map
   sampled under the box's footprint, the hull facet above the box centre giving the
   resting plane (a rigid flat bottom rests on the hull of its supports), so a box lying
   across another is tilted;
3. drops the box straight down with that orientation to its exact first contact: for every
   box already placed, the Minkowski difference of the two boxes (a convex polytope) gives
   the interval of vertical offsets at which they overlap; the first contact from above is
   the largest upper end of those intervals, or the floor. No interpenetration, exactly.

   With ``flat=True`` step 2 is skipped: the box keeps its yaw only and comes down flat.

A drop that leaves the bin's inner walls or tilts more than ``max_tilt_rad`` is retried at a
new point (a box that steep would slide off). ``redrop_object`` drops one box of a scene
again by the same rule (``_drop``, the one implementation of steps 2-3), e.g. after a failed
suction attempt nudged it.
"""

import dataclasses

import jax.numpy as jnp
import numpy as np
from scipy.spatial import ConvexHull, QhullError

from ..errors import InputError
from ._scene import BinSpec, Scene, bin_000, make_scene

_LAYOUTS = ("pile", "spread")
_SIGNS = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)


def _rng(key) -> np.random.Generator:
    import jax

    data = np.asarray(jax.random.key_data(key)).ravel().astype(np.uint64)
    return np.random.default_rng([int(x) for x in data])


def _corners(R, t, size):
    return (0.5 * _SIGNS * size) @ R.T + t


def _Rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _R_align_z(n):
    """The smallest rotation taking +z to the unit vector n."""
    z = np.array([0.0, 0.0, 1.0])
    v = np.cross(z, n)
    s, c = np.linalg.norm(v), float(n @ z)
    if s < 1e-12:
        return np.eye(3)
    K = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]]) / s
    a = np.arctan2(s, c)
    return np.eye(3) + np.sin(a) * K + (1 - np.cos(a)) * K @ K


def _overlap_interval(A, B):
    """Offsets t (along +z) at which the convex hull of corners A + t e_z meets that of B.

    Returns (t_lo, t_hi) or None when the vertical line misses B - A.
    """
    M = (B[:, None, :] - A[None, :, :]).reshape(-1, 3)
    try:
        eq = ConvexHull(M).equations  # n . x + d <= 0 inside, n unit
    except QhullError:
        return None
    nz, d = eq[:, 2], eq[:, 3]
    flat = np.abs(nz) < 1e-12
    if np.any(d[flat] > 1e-12):
        return None
    up, dn = nz > 1e-12, nz < -1e-12
    t_hi = np.min(-d[up] / nz[up])
    t_lo = np.max(-d[dn] / nz[dn])
    return (t_lo, t_hi) if t_lo <= t_hi else None


def _resting_normal(pts):
    """Upper-hull facet above the origin of (x, y, h) support points -> unit normal (z > 0)."""
    h = pts[:, 2]
    if h.max() - h.min() < 1e-6:
        return np.array([0.0, 0.0, 1.0])
    try:
        hull = ConvexHull(pts, qhull_options="QJ")
    except QhullError:
        return np.array([0.0, 0.0, 1.0])
    best = None
    for simplex, eq in zip(hull.simplices, hull.equations, strict=True):
        if eq[2] <= 1e-9:
            continue
        tri = pts[simplex, :2]
        # barycentric test of the origin
        T = np.array([tri[0] - tri[2], tri[1] - tri[2]]).T
        if abs(np.linalg.det(T)) < 1e-14:
            continue
        lam = np.linalg.solve(T, -tri[2])
        if lam.min() >= -1e-9 and lam.sum() <= 1 + 1e-9:
            z0 = -eq[3] / eq[2]  # plane height at the origin
            if best is None or z0 > best[0]:
                best = (z0, eq[:3])
    return np.array([0.0, 0.0, 1.0]) if best is None else best[1] / np.linalg.norm(best[1])


class _HeightMap:
    """Max height (bin frame, m) of what lies in each cell of the bin floor."""

    def __init__(self, inner, res=0.002):
        self.res = res
        self.nx = int(np.ceil(inner[0] / res))
        self.ny = int(np.ceil(inner[1] / res))
        self.x0, self.y0 = -inner[0] / 2, -inner[1] / 2
        self.h = np.zeros((self.ny, self.nx))

    def sample(self, xy):
        ix = np.clip(((xy[:, 0] - self.x0) / self.res).astype(int), 0, self.nx - 1)
        iy = np.clip(((xy[:, 1] - self.y0) / self.res).astype(int), 0, self.ny - 1)
        return self.h[iy, ix]

    def add_box(self, R, t, size):
        c = _corners(R, t, size)
        lo = np.floor((c[:, :2].min(0) - [self.x0, self.y0]) / self.res).astype(int)
        hi = np.ceil((c[:, :2].max(0) - [self.x0, self.y0]) / self.res).astype(int)
        lo = np.clip(lo, 0, [self.nx, self.ny])
        hi = np.clip(hi + 1, 0, [self.nx, self.ny])
        if np.any(hi <= lo):
            return
        # cell corners and centres, vertical rays from above: the box's top along each
        xs = self.x0 + (np.arange(lo[0], hi[0]) + 0.5) * self.res
        ys = self.y0 + (np.arange(lo[1], hi[1]) + 0.5) * self.res
        X, Y = np.meshgrid(xs, ys)
        top = np.full(X.shape, -np.inf)
        for dx in (-0.5, 0.5):
            for dy in (-0.5, 0.5):
                o = np.stack([X + dx * self.res, Y + dy * self.res, np.full(X.shape, 10.0)], -1)
                top = np.maximum(top, _vertical_hit(o, R, t, size))
        top = np.maximum(
            top, _vertical_hit(np.stack([X, Y, np.full(X.shape, 10.0)], -1), R, t, size)
        )
        sub = self.h[lo[1] : hi[1], lo[0] : hi[0]]
        self.h[lo[1] : hi[1], lo[0] : hi[0]] = np.maximum(sub, top)


def _vertical_hit(o, R, t, size):
    """Height where downward vertical rays from o (..., 3) first hit the box; -inf if missed."""
    d = np.array([0.0, 0.0, -1.0])
    o_obj = (o - t) @ R
    d_obj = R.T @ d
    half = 0.5 * size
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / np.where(np.abs(d_obj) < 1e-15, 1e-15, d_obj)
        t1, t2 = (-half - o_obj) * inv, (half - o_obj) * inv
    tn = np.minimum(t1, t2).max(-1)
    tf = np.maximum(t1, t2).min(-1)
    hit = (tn <= tf) & (tf > 0)
    return np.where(hit, o[..., 2] - tn, -np.inf)


_FOOT = np.linspace(-0.5, 0.5, 13)  # footprint samples per edge (fraction of its length)


def _drop(hm, placed, size, yaw, c_xy, inner, *, max_tilt_rad, flat):
    """The drop rule: settle one box onto the floor and the boxes ``placed`` (the one place
    of it; ``random_pile`` and ``redrop_object`` both drop through here).

    Args:
        hm: the ``_HeightMap`` of ``placed`` (the resting plane's supports).
        placed: list of (R (3, 3), t (3,), size (3,)) boxes in the bin frame (m).
        size: (3,) edge lengths of the dropped box (m), z its thickness.
        yaw: its rotation about the bin's z (rad).
        c_xy: (2,) its drop point, bin frame (m).
        inner: (3,) the bin's inner length, width, height (m; height 0: no rim check).
        max_tilt_rad: steepest resting tilt kept (rad).
        flat: True: no tilt (yaw only), the box comes straight down flat.

    Returns:
        (R, t): the box's resting orientation and centre in the bin frame (m), or None when
        the drop is rejected (tilted over ``max_tilt_rad``, leaving the inner walls or rising
        above the rim).
    """
    Rz = _Rz(yaw)
    if flat:
        R = Rz
    else:
        gx, gy = np.meshgrid(_FOOT * size[0], _FOOT * size[1])
        foot = np.stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)], -1) @ Rz.T
        h = hm.sample(foot[:, :2] + c_xy)
        n = _resting_normal(np.column_stack([foot[:, :2], h]))
        if np.arccos(np.clip(n[2], -1, 1)) > max_tilt_rad:
            return None
        R = _R_align_z(n) @ Rz
    t = np.array([c_xy[0], c_xy[1], 0.0])
    C = _corners(R, t, size)
    drop = -C[:, 2].min()  # the floor
    for Rj, tj, sj in placed:
        iv = _overlap_interval(C, _corners(Rj, tj, sj))
        if iv is not None:
            drop = max(drop, iv[1])
    t = t + [0.0, 0.0, drop]
    C = _corners(R, t, size)
    margin = 1e-4
    if np.any(np.abs(C[:, 0]) > inner[0] / 2 - margin) or np.any(
        np.abs(C[:, 1]) > inner[1] / 2 - margin
    ):
        return None
    if inner[2] > 0 and C[:, 2].max() > inner[2]:
        return None
    return R, t


def random_pile(
    key,
    *,
    n_objects: int = 6,
    bin: BinSpec | None = None,
    block_size_m=((0.040, 0.070), (0.040, 0.070), (0.020, 0.040)),
    spread_m=(0.05, 0.04),
    max_tilt_rad: float = 0.35,
    texture: str = "wood",
    n_slots: int | None = None,
    max_tries: int = 60,
    layout: str = "pile",
    flat: bool = False,
) -> Scene:
    """A random pile of ``n_objects`` boxes dropped into the bin (the papers' wooden blocks).

    SYNOPSIS
        scene = random_pile(jax.random.key(0), n_objects=6)
        k = topmost(scene)

    Args:
        key: JAX PRNG key; the same key gives the same pile (host-side numpy draws).
        n_objects: number of boxes, >= 1.
        bin: the bin (default ``bin_000()``: 300 x 200 x 200 mm, 260 x 200 mm effective).
        block_size_m: ((min, max) length, (min, max) width, (min, max) thickness) in m; each
            box draws uniformly, length >= width.
        spread_m: standard deviation (x, y) of the drop point about the bin centre (m);
            small values stack the boxes, large values spread them.
        max_tilt_rad: steepest resting tilt kept; steeper drops are retried elsewhere.
        texture: texture name of every box (``TEXTURES``; wood for the papers' blocks).
        n_slots: pad to this many slots (invalid extras) so piles of different sizes stack.
        max_tries: drops tried per object before giving up.
        layout: where the boxes are dropped (bin frame x, y, clipped so the box's width
            stays inside the effective area): ``"pile"`` (default) Gaussian about the bin
            centre with ``spread_m``, a heap; ``"spread"`` uniform over the effective area
            (``spread_m`` unused), the papers' hand-placed layouts across the whole bin, boxes
            partly lying on and occluding one another.
        flat: False (default): each box takes its tilt from the supports beneath. True: every
            box lies flat (yaw only; its z axis is exactly the bin's z), dropped straight down
            to its first contact, so boxes stack flat and may overhang (a flat-stacking
            variant; ``max_tilt_rad`` unused).

    The defaults draw exactly the numbers (and give exactly the piles) they always did.

    Returns:
        Scene (float64 poses in the base frame; box origin at its centre, z its thickness).

    Raises:
        InputError: n_objects < 1, block sizes that cannot fit the bin's effective area or
            height, an unknown layout, or a pile that cannot be built (too many / too large
            objects).
    """
    from ._scene import TEXTURES, pad_scene

    bin = bin_000() if bin is None else bin
    if isinstance(n_objects, bool) or not isinstance(n_objects, int | np.integer):
        raise InputError(f"n_objects must be an integer >= 1; got {n_objects!r}")
    if n_objects < 1:
        raise InputError(f"n_objects must be >= 1 (got {n_objects}); a pile needs an object")
    if texture not in TEXTURES:
        raise InputError(f"unknown texture {texture!r}; choose from {sorted(TEXTURES)}")
    if layout not in _LAYOUTS:
        raise InputError(f"unknown layout {layout!r}; choose one of {_LAYOUTS}")
    if not isinstance(flat, bool | np.bool_):
        raise InputError(f"flat must be True or False; got {flat!r}")
    sz = np.asarray(block_size_m, dtype=float)
    if sz.shape != (3, 2) or np.any(sz <= 0) or np.any(sz[:, 0] > sz[:, 1]):
        raise InputError(
            "block_size_m must be ((min, max) length, (min, max) width, (min, max) thickness)"
            " in metres, 0 < min <= max"
        )
    inner = np.asarray(bin.inner_m, dtype=float)
    eff = np.asarray(bin.effective_m, dtype=float)
    if sz[1, 0] >= min(eff) or sz[0, 0] >= max(eff) or sz[2, 0] >= max(inner[2], 1e-9):
        raise InputError(
            f"blocks of at least {1000 * sz[:, 0]} mm cannot fit the bin (effective area"
            f" {1000 * eff} mm, height {1000 * inner[2]:g} mm); choose smaller block_size_m"
        )
    area = np.prod(sz[:2, 0]) * n_objects
    if area > 3.0 * np.prod(eff):  # even three full layers could not hold them
        raise InputError(
            f"{n_objects} blocks of at least {1000 * sz[:2, 0]} mm cannot fit a"
            f" {1000 * eff} mm bin area; drop fewer objects"
        )
    rng = _rng(key)
    hm = _HeightMap(inner)
    placed = []  # (R, t, size) in the bin frame
    T_bin = bin.T
    for k in range(n_objects):
        for _ in range(max_tries):
            lw = np.sort(rng.uniform(sz[:2, 0], sz[:2, 1]))[::-1]
            size = np.array([lw[0], lw[1], rng.uniform(*sz[2])])
            yaw = rng.uniform(-np.pi, np.pi)
            if layout == "pile":
                c_xy = rng.normal(0.0, spread_m)
            else:  # "spread"
                c_xy = rng.uniform(-eff / 2, eff / 2)
            c_xy = np.clip(c_xy, -eff / 2 + size[1] / 2, eff / 2 - size[1] / 2)
            pose = _drop(hm, placed, size, yaw, c_xy, inner, max_tilt_rad=max_tilt_rad, flat=flat)
            if pose is not None:
                break
        else:
            raise InputError(
                f"could not place object {k} of {n_objects} in {max_tries} drops; drop fewer"
                " or smaller objects"
            )
        placed.append((*pose, size))
        hm.add_box(*pose, size)

    T = np.zeros((n_objects, 4, 4))
    for i, (R, t, _) in enumerate(placed):
        T_bin_obj = np.eye(4)
        T_bin_obj[:3, :3], T_bin_obj[:3, 3] = R, t
        T[i] = T_bin @ T_bin_obj
    albedo = np.array([0.62, 0.50, 0.36]) * (1.0 + 0.03 * rng.standard_normal((n_objects, 1)))
    tex = np.column_stack(
        [
            rng.uniform(-0.12, 0.12, n_objects),  # ring axis offset y (m)
            rng.uniform(0.03, 0.15, n_objects),  # ring axis offset z (m)
            rng.uniform(0, 2 * np.pi, n_objects),  # waviness phase
            rng.uniform(0.8, 1.25, n_objects),  # ring spacing scale
        ]
    )
    scene = make_scene(
        T,
        np.array([p[2] for p in placed]),
        bin=bin,
        albedo=np.clip(albedo, 0, 1),
        texture=[TEXTURES[texture]] * n_objects,
        tex_params=tex,
    )
    return scene if n_slots is None else pad_scene(scene, n_slots)


def redrop_object(
    key,
    scene: Scene,
    k,
    *,
    radius_m: float = 0.03,
    max_tries: int = 60,
    bin: BinSpec | None = None,
    flat: bool = False,
    max_tilt_rad: float = 0.35,
) -> Scene:
    """Object ``k`` lifted and dropped again (a failed suction attempt nudged it), the rest as
    they lay.

    SYNOPSIS
        k = int(topmost(scene))
        scene = redrop_object(jax.random.key(1), scene, k)   # the pick failed

    The box falls by ``random_pile``'s drop rule (resting plane from the supports beneath,
    exact first contact from above, no interpenetration) onto the other VALID objects and the
    floor (invalid slots are ignored). Its drop point (bin frame x, y) is uniform within
    ``radius_m`` of its old centre, its yaw the old yaw (the direction of its x edge on the
    bin floor) + uniform(-0.3, 0.3) rad; the point is clipped to the effective area as in
    ``random_pile``. It lands with its z edge vertical or tilted by its supports (the pile's
    convention: z is the thickness). If no drop within ``radius_m`` fits in ``max_tries``,
    ``max_tries`` more are tried anywhere in the effective area. Host-side, deterministic per
    key.

    Args:
        key: JAX PRNG key; the same key gives the same scene.
        scene: one (unbatched, concrete) Scene in ``bin``.
        k: slot index of a valid object (int or integer scalar array).
        radius_m: radius (m) of the disc of drop points about the old centre, >= 0.
        max_tries: drops tried near the old centre (and as many again anywhere), >= 1.
        bin: the bin the scene lies in (default ``bin_000()``); its effective area bounds the
            drop points. The Scene stores the bin's pose and inner size but not its effective
            area, so ``bin`` must match the scene's pose and inner size.
        flat: drop the box flat (yaw only), as ``random_pile(flat=True)``.
        max_tilt_rad: steepest resting tilt kept (rad), as in ``random_pile``.

    Returns:
        Scene: slot ``k``'s pose (``T_base_obj[k]``, float64, base frame) changed; its size,
        texture, albedo and every other slot unchanged (bit for bit).

    Raises:
        InputError: a batched scene, ``k`` out of range or an invalid slot, a ``bin`` that is
            not the scene's, bad options, or no drop that fits anywhere in the bin.
    """
    bin = bin_000() if bin is None else bin
    if np.ndim(scene.T_base_obj) != 3:
        raise InputError(
            "redrop_object takes one scene; index a batched scene first (scene[i] via jax.tree.map)"
        )
    k_arr = np.asarray(k)
    if isinstance(k, bool) or k_arr.ndim != 0 or not np.issubdtype(k_arr.dtype, np.integer):
        raise InputError(f"k must be an integer slot index (e.g. int(topmost(scene))); got {k!r}")
    n = scene.n_slots
    valid = np.asarray(scene.valid)
    if not 0 <= int(k_arr) < n or not valid[int(k_arr)]:
        raise InputError(
            f"object {k} is not a valid object of the scene ({n} slots, valid"
            f" {np.flatnonzero(valid).tolist()}); pass one of those"
        )
    k = int(k_arr)
    try:
        radius_m = float(radius_m)
    except (TypeError, ValueError):
        radius_m = float("nan")
    if not np.isfinite(radius_m) or radius_m < 0:
        raise InputError(f"radius_m must be a finite distance >= 0 m; got {radius_m!r}")
    if isinstance(max_tries, bool) or not isinstance(max_tries, int | np.integer) or max_tries < 1:
        raise InputError(f"max_tries must be an integer >= 1; got {max_tries!r}")
    if not isinstance(flat, bool | np.bool_):
        raise InputError(f"flat must be True or False; got {flat!r}")
    T_bin = np.asarray(scene.T_base_bin, dtype=np.float64)
    inner = np.asarray(scene.bin_inner_m, dtype=np.float64)
    if not (np.allclose(bin.T, T_bin, atol=1e-9) and np.allclose(bin.inner_m, inner, atol=1e-9)):
        raise InputError(
            f"the scene's bin (inner {1000 * inner} mm at {np.round(T_bin[:3, 3], 4).tolist()} m)"
            f" is not `bin` (inner {1000 * np.asarray(bin.inner_m)} mm at"
            f" {np.round(bin.T[:3, 3], 4).tolist()} m); pass bin= the BinSpec the scene was"
            " built with"
        )
    eff = np.asarray(bin.effective_m, dtype=float)

    T_bin_obj = np.linalg.inv(T_bin) @ np.asarray(scene.T_base_obj, dtype=np.float64)
    sizes = np.asarray(scene.size_m, dtype=np.float64)
    hm = _HeightMap(inner)
    placed = []
    for j in np.flatnonzero(valid):
        if j != k:
            R, t = T_bin_obj[j, :3, :3], T_bin_obj[j, :3, 3]
            placed.append((R, t, sizes[j]))
            hm.add_box(R, t, sizes[j])
    size = sizes[k]
    c0 = T_bin_obj[k, :2, 3]
    x_axis = T_bin_obj[k, :2, 0]
    yaw0 = float(np.arctan2(x_axis[1], x_axis[0])) if np.hypot(*x_axis) > 1e-9 else 0.0

    rng = _rng(key)
    lo, hi = -eff / 2 + size[1] / 2, eff / 2 - size[1] / 2
    for attempt in range(2 * max_tries):
        yaw = yaw0 + rng.uniform(-0.3, 0.3)
        if attempt < max_tries:  # near the old centre, uniform over the disc
            r, a = radius_m * np.sqrt(rng.uniform()), rng.uniform(-np.pi, np.pi)
            c_xy = c0 + r * np.array([np.cos(a), np.sin(a)])
        else:  # anywhere in the effective area
            c_xy = rng.uniform(-eff / 2, eff / 2)
        c_xy = np.clip(c_xy, lo, hi)
        pose = _drop(hm, placed, size, yaw, c_xy, inner, max_tilt_rad=max_tilt_rad, flat=flat)
        if pose is not None:
            break
    else:
        raise InputError(
            f"could not drop object {k} again in {2 * max_tries} tries (within {radius_m} m of"
            " its old place, then anywhere in the bin); remove objects or raise max_tries"
        )
    T_new = np.eye(4)
    T_new[:3, :3], T_new[:3, 3] = pose
    T_new = T_bin @ T_new
    T = scene.T_base_obj.at[k].set(jnp.asarray(T_new, dtype=scene.T_base_obj.dtype))
    return dataclasses.replace(scene, T_base_obj=T)
