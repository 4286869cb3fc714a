"""Scene pytrees of the synthetic world: boxes in a bin (or on a belt), the light, the bin.

Frames (``docs/conventions.md``): the base frame has z up; the bin frame ``bin`` has its
origin at the centre of the bin floor, x along the bin's length, y along its width, z up;
each object frame ``obj`` has its origin at the box centre with the box's edges along its
axes. Metres and radians throughout; geometry is float64 unless a function says otherwise.
"""

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float, Int

from ..errors import InputError

# Texture codes (``Scene.texture``). ``print`` and ``film`` are paper 002's objects (the
# charging cradle's printed top; the travel adapter's label under a wrinkled plastic wrap,
# whose wrinkles perturb the specular normal): both box-filtered over each pixel's footprint.
# ``newsprint`` and ``magazine`` are paper 003's recycling grades (narrow text columns and a
# halftone photo; a strong-contrast halftone photo and bold text lines), box-filtered too.
WOOD, PAPER, CARDBOARD, PLASTIC, CLOTH, METAL, RANDOM, PLAIN, PRINT, FILM = range(10)
NEWSPRINT, MAGAZINE = 10, 11  # appended: the codes above keep their numbers
TEXTURES = {
    "wood": WOOD,
    "paper": PAPER,
    "cardboard": CARDBOARD,
    "plastic": PLASTIC,
    "cloth": CLOTH,
    "metal": METAL,
    "random": RANDOM,
    "plain": PLAIN,
    "print": PRINT,
    "film": FILM,
    "newsprint": NEWSPRINT,
    "magazine": MAGAZINE,
}

# Face codes of a hit (``Frame.face``): the box face +x, -x, +y, -y, +z, -z of the object
# frame (0..5); bin and belt surfaces: 6 floor / belt, 7..10 the walls at +x, -x, +y, -y
# (seen from inside), 11 rim, 12 table; 13 nothing hit.
FACE_FLOOR, FACE_WALL, FACE_RIM, FACE_TABLE, FACE_NONE = 6, 7, 11, 12, 13


@dataclasses.dataclass(frozen=True)
class BinSpec:
    """A bin (open-top box) or, with ``height_m == 0``, a flat belt / floor.

    Fields:
        inner_m: inner length (x), width (y), height (z) in metres.
        effective_m: length and width of the area objects are dropped into (m), centred.
        wall_m: wall thickness (m); the rim is the top of the walls.
        T_base_bin: 4x4 float64, the bin floor centre in the base frame.
        floor_albedo, wall_albedo, table_albedo: RGB reflectances in [0, 1].
    """

    inner_m: tuple[float, float, float] = (0.300, 0.200, 0.200)
    effective_m: tuple[float, float] = (0.260, 0.200)
    wall_m: float = 0.010
    T_base_bin: tuple = tuple(map(tuple, np.eye(4)))
    # a dark grey plastic bin: with lighter walls the rim, close to the light, outshines the
    # topmost block and no histogram threshold can find it (the papers' premise needs this)
    floor_albedo: tuple[float, float, float] = (0.08, 0.08, 0.09)
    wall_albedo: tuple[float, float, float] = (0.12, 0.12, 0.13)
    table_albedo: tuple[float, float, float] = (0.12, 0.12, 0.12)

    @property
    def T(self) -> np.ndarray:
        """``T_base_bin`` as a numpy 4x4 float64 array."""
        return np.asarray(self.T_base_bin, dtype=np.float64)


def _T_at(p) -> tuple:
    T = np.eye(4)
    T[:3, 3] = p
    return tuple(map(tuple, T))


def bin_000() -> BinSpec:
    """The bin of Hema et al. (000 / 001): 300 x 200 x 200 mm, effective area 260 x 200 mm,
    its floor centre at ``BIN_ORIGIN_BASE``."""
    from ._rigs import BIN_ORIGIN_BASE

    return BinSpec(T_base_bin=_T_at(BIN_ORIGIN_BASE))


def bin_002() -> BinSpec:
    """The bin of paper 002's dual-arm cell: 340 x 260 x 120 mm (effective 320 x 240 mm), for
    10 or more charging cradles and travel adapters, its floor centre at ``BIN_ORIGIN_BASE``
    (under ``rig("dualarm")``, whose two cameras both see its whole floor)."""
    from ._rigs import BIN_ORIGIN_BASE

    return BinSpec(
        inner_m=(0.340, 0.260, 0.120), effective_m=(0.320, 0.240), T_base_bin=_T_at(BIN_ORIGIN_BASE)
    )


def belt_003() -> BinSpec:
    """The conveyor belt of Faibish et al. (003): a flat dark belt 0.6 m wide (y), long (x),
    its centre under the cameras at ``BIN_ORIGIN_BASE``."""
    from ._rigs import BIN_ORIGIN_BASE

    return BinSpec(
        inner_m=(2.0, 0.6, 0.0),
        effective_m=(2.0, 0.5),
        wall_m=0.0,
        T_base_bin=_T_at(BIN_ORIGIN_BASE),
        floor_albedo=(0.10, 0.11, 0.12),
        table_albedo=(0.10, 0.11, 0.12),
    )


class Scene(eqx.Module):
    """Boxes in a bin: the scene pytree the renderer takes (one scene; ``jax.vmap`` batches).

    Every object is a box; ``valid`` masks unused slots so scenes with different object
    counts share shapes. Object ids in masks and in ``topmost`` are slot indices ``k``
    (mask value ``k + 1``; 0 = bin, belt or table).

    Fields:
        T_base_obj: (n, 4, 4) float64, each box's centre and axes in the base frame (m).
        size_m: (n, 3) float64, full edge lengths along the object's x, y, z (m).
        albedo: (n, 3) RGB base reflectance in [0, 1] (monochrome renders use its luminance).
        texture: (n,) int32 texture code (``TEXTURES``).
        tex_params: (n, 4) per-object texture phases / offsets (unitless, m).
        specular: (n,) specular reflectance (0 = matte).
        shininess: (n,) Blinn-Phong exponent.
        valid: (n,) bool, False for empty slots (removed or padding objects).
        T_base_bin: (4, 4) float64, the bin floor centre.
        bin_inner_m: (3,) inner length, width, height (m); height 0 = a flat belt.
        bin_wall_m: () wall thickness (m).
        bin_albedo: (3, 3) RGB albedo of floor, walls, table.
        textures_used: static tuple of the texture codes the renderer evaluates.
    """

    T_base_obj: Float[Array, "n 4 4"]
    size_m: Float[Array, "n 3"]
    albedo: Float[Array, "n 3"]
    texture: Int[Array, " n"]
    tex_params: Float[Array, "n 4"]
    specular: Float[Array, " n"]
    shininess: Float[Array, " n"]
    valid: Bool[Array, " n"]
    T_base_bin: Float[Array, "4 4"]
    bin_inner_m: Float[Array, " 3"]
    bin_wall_m: Float[Array, ""]
    bin_albedo: Float[Array, "3 3"]
    textures_used: tuple[int, ...] = eqx.field(static=True, default=(WOOD,))

    @property
    def n_slots(self) -> int:
        """Number of object slots (valid or not)."""
        return self.T_base_obj.shape[-3]


BinScene = Scene


def make_scene(
    T_base_obj,
    size_m,
    *,
    bin: BinSpec | None = None,
    albedo=None,
    texture=None,
    tex_params=None,
    specular=None,
    shininess=None,
    valid=None,
) -> Scene:
    """Build a :class:`Scene` from object poses and sizes (host-side, validates input).

    Args:
        T_base_obj: (n, 4, 4) box poses in the base frame (m), float64.
        size_m: (n, 3) full box edge lengths (m), all > 0.
        bin: the bin (default ``bin_000()``).
        albedo: (n, 3) RGB in [0, 1] (default light wood).
        texture: (n,) texture codes or names (default wood).
        tex_params: (n, 4) texture phases (default zeros).
        specular, shininess: (n,) (default matte 0, 20).
        valid: (n,) bool (default all True).

    Returns:
        Scene. Raises InputError on shapes that do not match or non-positive sizes.
    """
    bin = bin_000() if bin is None else bin
    T = np.asarray(T_base_obj, dtype=np.float64).reshape(-1, 4, 4)
    n = T.shape[0]
    size = np.asarray(size_m, dtype=np.float64).reshape(-1, 3)
    if size.shape[0] != n:
        raise InputError(f"size_m has {size.shape[0]} rows for {n} poses; give one per object")
    if np.any(size <= 0):
        raise InputError("every box size must be > 0 m; check size_m")

    def per(x, default, shape, dtype):
        if x is None:
            return np.broadcast_to(np.asarray(default, dtype), (n, *shape)).copy()
        x = np.asarray(x, dtype)
        return np.broadcast_to(x, (n, *shape)).copy()

    if texture is not None and any(isinstance(t, str) for t in np.atleast_1d(texture)):
        try:
            texture = [TEXTURES[t] for t in np.atleast_1d(texture)]
        except KeyError as e:
            raise InputError(f"unknown texture {e}; choose from {sorted(TEXTURES)}") from None
    tex = per(texture, WOOD, (), np.int32)
    ba = np.array([bin.floor_albedo, bin.wall_albedo, bin.table_albedo])
    return Scene(
        T_base_obj=jnp.asarray(T),
        size_m=jnp.asarray(size),
        albedo=jnp.asarray(per(albedo, (0.62, 0.50, 0.36), (3,), np.float64)),
        texture=jnp.asarray(tex),
        tex_params=jnp.asarray(per(tex_params, 0.0, (4,), np.float64)),
        specular=jnp.asarray(per(specular, 0.0, (), np.float64)),
        shininess=jnp.asarray(per(shininess, 20.0, (), np.float64)),
        valid=jnp.asarray(per(valid, True, (), bool)),
        T_base_bin=jnp.asarray(bin.T),
        bin_inner_m=jnp.asarray(bin.inner_m, dtype=jnp.float64),
        bin_wall_m=jnp.asarray(bin.wall_m, dtype=jnp.float64),
        bin_albedo=jnp.asarray(ba),
        textures_used=tuple(sorted({int(t) for t in tex})) or (WOOD,),
    )


def pad_scene(scene: Scene, n: int) -> Scene:
    """``scene`` with ``n`` object slots: extra slots are invalid copies (for vmap batches).

    Raises InputError if the scene already holds more than ``n`` slots.
    """
    m = scene.n_slots
    if n < m:
        raise InputError(f"cannot pad a scene of {m} slots to {n}; pass n >= {m}")
    if n == m:
        return scene

    def pad(x, fill_valid=False):
        reps = jnp.repeat(x[-1:], n - m, axis=0)
        if fill_valid:
            reps = jnp.zeros_like(reps)
        return jnp.concatenate([x, reps], axis=0)

    return dataclasses.replace(
        scene,
        T_base_obj=pad(scene.T_base_obj),
        size_m=pad(scene.size_m),
        albedo=pad(scene.albedo),
        texture=pad(scene.texture),
        tex_params=pad(scene.tex_params),
        specular=pad(scene.specular),
        shininess=pad(scene.shininess),
        valid=pad(scene.valid, fill_valid=True),
    )


def stack_scenes(scenes) -> Scene:
    """Stack scenes of equal slot counts (see ``pad_scene``) into one batched Scene for vmap."""
    scenes = list(scenes)
    if not scenes:
        raise InputError("stack_scenes needs at least one scene")
    n = max(s.n_slots for s in scenes)
    scenes = [pad_scene(s, n) for s in scenes]
    used = tuple(sorted(set().union(*[s.textures_used for s in scenes])))
    scenes = [dataclasses.replace(s, textures_used=used) for s in scenes]
    return jax.tree.map(lambda *x: jnp.stack(x), *scenes)


def box_corners(T_base_obj: Float[Array, "4 4"], size_m: Float[Array, " 3"]):
    """The 8 corners of a box in the base frame, (8, 3) m; works on numpy or jax arrays."""
    xp = jnp if isinstance(T_base_obj, jax.Array) else np
    s = xp.asarray([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    p_obj = 0.5 * s * size_m
    return p_obj @ T_base_obj[:3, :3].T + T_base_obj[:3, 3]


def top_face(scene: Scene) -> Int[Array, " n"]:
    """Each object's top face: the face code (0..5 = +x, -x, +y, -y, +z, -z of the object
    frame) whose outward normal points most upward (base +z). Shape (n,), int32."""
    R = scene.T_base_obj[..., :3, :3]
    up = R[..., 2, :]  # base z of each object axis, (..., n, 3)
    axis = jnp.argmax(jnp.abs(up), axis=-1)
    sign = jnp.take_along_axis(up, axis[..., None], axis=-1)[..., 0]
    return (2 * axis + jnp.where(sign >= 0, 0, 1)).astype(jnp.int32)


def object_heights(scene: Scene) -> Float[Array, " n"]:
    """Height of each object's highest point above the bin floor (m), (n,); -inf if invalid."""
    s = jnp.asarray([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)])
    p_obj = 0.5 * s[None] * scene.size_m[..., None, :]  # (n, 8, 3)
    p_base = jnp.einsum("...nij,...nkj->...nki", scene.T_base_obj[..., :3, :3], p_obj)
    p_base = p_base + scene.T_base_obj[..., None, :3, 3]
    up = scene.T_base_bin[..., None, 2, :3]
    h = (
        jnp.einsum("...nkj,...j->...nk", p_base, up[..., 0, :])
        - jnp.einsum("...j,...j->...", scene.T_base_bin[..., :3, 3], scene.T_base_bin[..., 2, :3])[
            ..., None, None
        ]
    )
    return jnp.where(scene.valid, jnp.max(h, axis=-1), -jnp.inf)


def topmost(scene: Scene) -> Int[Array, ""]:
    """The topmost object: the valid object whose highest point is highest above the bin floor.

    This is also the object closest to a camera looking straight down from above (its
    highest point is unoccluded from above, and the depth map's smallest object depth falls
    on it). Returns the slot index (int32 scalar), -1 if no object is valid. vmaps.

    Ties are broken by slot order (``argmax``: the lowest slot of the equally high ones), so
    of identical blocks lying flat side by side it picks one arbitrarily; ``topmost_ids``
    gives all objects within a tolerance of the highest.
    """
    h = object_heights(scene)
    return jnp.where(jnp.any(scene.valid), jnp.argmax(h), -1).astype(jnp.int32)


def topmost_ids(scene: Scene, *, tol_m: float = 1e-3) -> np.ndarray:
    """Host-side: every valid object whose highest point (``object_heights``, above the bin
    floor) is within ``tol_m`` of the highest valid object's.

    Identical blocks lying flat side by side are equally topmost; ``topmost`` picks one of
    them by slot order, this marks them all.

    Args:
        scene: a concrete Scene; a batched one (leading axes) gives one row per scene.
        tol_m: height tolerance (m), finite and >= 0.

    Returns:
        (n_slots,) bool numpy array (``(..., n_slots)`` for a batch): True for the topmost
        objects, all False if no object is valid.

    Raises:
        InputError: ``tol_m`` negative, not finite or not a number.
    """
    try:
        tol = float(tol_m)
    except (TypeError, ValueError):
        tol = float("nan")
    if not np.isfinite(tol) or tol < 0:
        raise InputError(f"tol_m must be a finite height >= 0 m; got {tol_m!r}")
    h = np.asarray(object_heights(scene), dtype=np.float64)
    valid = np.asarray(scene.valid, dtype=bool)
    h_top = np.max(np.where(valid, h, -np.inf), axis=-1, keepdims=True)
    return valid & (h >= h_top - tol)


def remove_object(scene: Scene, k) -> Scene:
    """The scene with object ``k`` picked: its slot becomes invalid, the rest stay as they lay.

    Args:
        scene: a Scene.
        k: slot index (int or int32 scalar); out-of-range raises InputError when concrete.
    """
    if isinstance(k, int | np.integer) and not 0 <= int(k) < scene.n_slots:
        raise InputError(f"object {k} does not exist; the scene has {scene.n_slots} slots")
    return dataclasses.replace(scene, valid=scene.valid.at[k].set(False))


def point_inside_objects(scene: Scene, p_base) -> np.ndarray:
    """Host-side: which valid objects contain the base-frame point ``p_base`` (3,), (n,) bool."""
    T = np.asarray(scene.T_base_obj)
    size = np.asarray(scene.size_m)
    p_obj = np.einsum("nji,nj->ni", T[:, :3, :3], np.asarray(p_base)[None] - T[:, :3, 3])
    inside = np.all(np.abs(p_obj) < 0.5 * size, axis=-1)
    return inside & np.asarray(scene.valid)


def check_cameras(scene: Scene, T_base_cams) -> None:
    """Raise InputError if any camera centre lies inside an object or below the bin floor.

    Args:
        scene: a (single, concrete) Scene.
        T_base_cams: (cams, 4, 4) camera poses in the base frame (m).
    """
    T_bin = np.asarray(scene.T_base_bin)
    for k, T in enumerate(np.asarray(T_base_cams)):
        c = T[:3, 3]
        inside = np.flatnonzero(point_inside_objects(scene, c))
        if inside.size:
            raise InputError(
                f"camera {k} at {np.round(c, 4).tolist()} m lies inside object {inside[0]};"
                " move the camera (T_base_flange / view_pose height) or the objects"
            )
        if (T_bin[:3, :3].T @ (c - T_bin[:3, 3]))[2] <= 0:
            raise InputError(f"camera {k} is at or below the bin floor; raise it above the bin")


class Light(eqx.Module):
    """The light of every synthetic capture, and the exposure (see ``LIGHT_PRESETS``).

    One Light serves every renderer: ``render_view`` / ``render_stereo`` / ``render_batch``
    (bins, conveyor belts) and ``synth_calib_capture`` (calibration targets). Each reads the
    fields of its illumination model:

    Bin and belt scenes: a point light, ambient light and the exposure:
        p_bin: (3,) light position in the bin frame (m).
        power: radiant intensity scale: irradiance = power * cos / r^2 (r in m).
        ambient: ambient irradiance (same units as power / r^2).
        specular: added to every object's own specular reflectance (0 = only the objects'
            own lobes, e.g. plastic and metal sheets; wooden blocks are matte).
        gradient: (2,) uneven lighting: irradiance times (1 + g . (x, y)_bin / 0.1 m).
    Calibration targets (static floats): an even light with a linear gradient across the image,
        flat_level_dn: DN of albedo 1 at the image centre at gain 1.
        flat_gradient: relative change from the image centre to the edge along
            ``flat_gradient_angle_rad`` (image x towards y): ``L = level (1 + g r)``, r the
            projection of ``(q - centre) / (W / 2)`` on that direction.
    Both:
        gain: exposure: bins, pixel value = gain * radiance (1.0 = full scale); targets,
            ``level = flat_level_dn * gain``.
        noise: False renders without shot and read noise (still quantised; static).
    Bin and belt scenes, a ring light with diffuser (paper 002; keywords only; the defaults
    keep the point light):
        ring_samples: 0 = the point light at ``p_bin``; n > 0 = a ring light: n point
            sources evenly on a horizontal circle (bin frame) of ``ring_radius_m`` about
            ``p_bin``, ``power / n`` each, each with its own shadow rays (soft shadows).
        ring_radius_m: the ring's radius (m).
        diffuser_rad: the angular spread (1 sigma, rad) of each source's diffuser patch as
            seen from the surface: the Blinn-Phong lobe ``(n.h)^s`` becomes ``(s' / s)
            (n.h)^s'`` with ``1 / s' = 1 / s + diffuser_rad^2 / 4`` (a Gaussian lobe of
            half-vector variance ``1 / s`` convolved with the source's, energy kept).
        polariser: () float64, the fraction of the ring light's specular lobe that a
            polarising filter lets through (1 = no filter; a traced field, so the filtered
            and unfiltered rings share one compiled render; the point light takes only 1).
            The exposure is taken as re-set for the filter's loss of diffuse light, so the
            diffuse term is unchanged.

    ``Light(...)`` takes every field as a keyword (plain numbers; the bin fields become
    float64 arrays); the defaults are the ``"default"`` preset and the calibration captures'
    230 DN with a 15 % gradient. The sensor (noise levels, black level, blur) is a ``Sensor``.
    Raises InputError if ``p_bin`` / ``gradient`` do not end in 3 / 2 values.
    """

    p_bin: Float[Array, " 3"]
    power: Float[Array, ""]
    ambient: Float[Array, ""]
    specular: Float[Array, ""]
    gain: Float[Array, ""]
    gradient: Float[Array, " 2"]
    flat_level_dn: float = eqx.field(static=True)
    flat_gradient: float = eqx.field(static=True)
    flat_gradient_angle_rad: float = eqx.field(static=True)
    noise: bool = eqx.field(static=True)
    polariser: Float[Array, ""]
    ring_samples: int = eqx.field(static=True)
    ring_radius_m: float = eqx.field(static=True)
    diffuser_rad: float = eqx.field(static=True)

    def __init__(self, p_bin=(0.02, 0.01, 0.26), power=0.03, ambient=0.06, specular=0.0,
                 gain=1.0, gradient=(0.0, 0.0), *, flat_level_dn=230.0, flat_gradient=0.15,
                 flat_gradient_angle_rad=0.5, noise=True, ring_samples=0, ring_radius_m=0.0,
                 diffuser_rad=0.0, polariser=1.0):  # fmt: skip
        f = lambda x: jnp.asarray(x, dtype=jnp.float64)  # noqa: E731
        self.p_bin, self.power, self.ambient = f(p_bin), f(power), f(ambient)
        self.specular, self.gain, self.gradient = f(specular), f(gain), f(gradient)
        if self.p_bin.shape[-1:] != (3,) or self.gradient.shape[-1:] != (2,):
            raise InputError(
                f"Light: p_bin must be (3,) m and gradient (2,) per 0.1 m along bin x, y; got"
                f" shapes {self.p_bin.shape}, {self.gradient.shape} (a calibration target's"
                " image gradient is flat_gradient)"
            )
        self.flat_level_dn = float(flat_level_dn)
        self.flat_gradient = float(flat_gradient)
        self.flat_gradient_angle_rad = float(flat_gradient_angle_rad)
        self.noise = bool(noise)
        if int(ring_samples) < 0 or float(ring_radius_m) < 0 or float(diffuser_rad) < 0:
            raise InputError(
                f"Light: ring_samples ({ring_samples}), ring_radius_m ({ring_radius_m} m) and"
                f" diffuser_rad ({diffuser_rad} rad) must be >= 0"
            )
        self.polariser = f(polariser)
        if not isinstance(self.polariser, jax.core.Tracer) and (
            not 0.0 <= float(self.polariser) <= 1.0
            or (int(ring_samples) == 0 and float(self.polariser) != 1.0)
        ):
            raise InputError(
                f"Light: polariser ({polariser}) is the fraction of the ring light's specular"
                " lobe let through, in [0, 1]; it needs ring_samples > 0 (the point light has"
                " no filter)"
            )
        self.ring_samples = int(ring_samples)
        self.ring_radius_m = float(ring_radius_m)
        self.diffuser_rad = float(diffuser_rad)


def make_light(**fields) -> Light:
    """``Light(**fields)``: a :class:`Light` from plain numbers (float64), keywords only.

    Args:
        fields: any of ``Light``'s fields, e.g. ``p_bin`` (3,) in the bin frame (m),
            ``power``, ``ambient``, ``specular``, ``gain``, ``gradient`` (2,) per 0.1 m.
    """
    return Light(**fields)


def get_light(light) -> Light:
    """A Light from a preset name (``LIGHT_PRESETS``) or a Light (returned as is)."""
    if isinstance(light, Light):
        return light
    if not isinstance(light, str) or light not in LIGHT_PRESETS:
        raise InputError(
            f"unknown light {light!r}; give a binjax.synth.Light or one of {sorted(LIGHT_PRESETS)}"
        )
    return make_light(**LIGHT_PRESETS[light])


# Presets. "default": a point light 260 mm above the bin floor, near the axis (the papers'
# premise: higher objects are nearer the light, so brighter). "uneven": the light low and to
# one side plus a brightness gradient. "specular": the default light with a strong specular
# lobe on every object (the papers' "albedo effect"). "over": a strong distant flood light
# and a long exposure, so most surfaces saturate (over-illumination). "conveyor": a high,
# even light over the belt (003's uniform lighting). "ring": paper 002's ring light with
# diffuser around the fixed pair (``rig("dualarm")``, lenses 861 mm above the floor): 16
# sources on a 100 mm radius ring 10 mm below the lenses, each a diffuser patch of 0.06 rad,
# so nearly coaxial (5-9 degrees off the optical axes over the bin). "ring_polarised": the
# same with a polarising filter that lets 10 % of the specular lobe through. "diffuse": Hema
# et al.'s indirect lighting ("direct lighting of the bin is avoided"; "the top object is
# brightest due to occlusions"): an area light over the bin, 12 sources (each a 0.25 rad
# diffuser patch) on a 200 mm radius ring 700 mm above the bin floor, each with its own
# shadow rays, so the bin walls and neighbouring blocks shade lower surfaces softly (an
# ambient-occlusion-like darkening) on top of the 1 / r^2 falloff; a small ambient. Under
# ``rig("stereo70")`` 450 mm above the floor a wooden block's top on the floor renders at
# about 64 % of full scale (58 % near the bin's corners), the top of a 6-block pile at about
# 75-85 %; a top at the rim height (200 mm) would reach full scale.
LIGHT_PRESETS = {
    "default": dict(p_bin=(0.02, 0.01, 0.26), power=0.03, ambient=0.06),
    "uneven": dict(p_bin=(0.12, 0.08, 0.30), power=0.04, ambient=0.04, gradient=(0.4, 0.2)),
    "specular": dict(p_bin=(0.02, 0.01, 0.26), power=0.03, ambient=0.06, specular=1.0),
    "over": dict(p_bin=(0.0, 0.0, 3.0), power=6.0, ambient=0.3, gain=2.5),
    "conveyor": dict(p_bin=(0.0, 0.05, 1.2), power=1.2, ambient=0.1),
    "ring": dict(
        p_bin=(0.0, 0.0, 0.851),
        power=0.5,
        ambient=0.05,
        ring_samples=16,
        ring_radius_m=0.10,
        diffuser_rad=0.06,
    ),
    "ring_polarised": dict(
        p_bin=(0.0, 0.0, 0.851),
        power=0.5,
        ambient=0.05,
        ring_samples=16,
        ring_radius_m=0.10,
        diffuser_rad=0.06,
        polariser=0.1,
    ),
    "diffuse": dict(
        p_bin=(0.0, 0.0, 0.70),
        power=0.65,
        ambient=0.04,
        ring_samples=12,
        ring_radius_m=0.20,
        diffuser_rad=0.25,
    ),
}
