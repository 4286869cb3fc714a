"""Paper 003's sorting world: paper grades and non-paper objects on the conveyor, frames of a
few objects each under ``rig("faibish")``, and the contact ultrasonic probe.

Classes (the paper names five, A..E, without saying which; the reading here): A office paper
(single sheets, piles of 1-50 sheets, books), B newsprint, C magazine (glossy), D cardboard
(paper grades: fibre for the pulper) and E non-paper (plastic film, metal sheet, dark cloth,
wood). ``SORT_CLASSES`` names them in label order; ``PAPER_LABELS`` are A..D.

Materials (``SORT_MATERIALS``): texture, colour, gloss, thickness and the through-thickness
speed of sound the probe sees. The speeds assumed (m/s): paper grades 1400-1800 (a 0.10 mm
sheet at 1450 m/s gives the paper's 69 ns reading), cardboard 600-900 (the flutes' air),
plastic film 2000-2500, metal sheet 5000-6300, wood across the grain 1100-1500; cloth (a
weave with air between the threads) passes no usable pulse: its reading is NaN.

The probe (``probe_reads``): two pads ``PROBE_PAD_SPACING_M`` apart pressed on the object at
the pick point, 10 reads at 2 Hz (the paper's MSR window): ``delay = thickness / speed`` plus
Gaussian read noise and impulse outliers; a read is valid only with both pads on the object
(else NaN): a probe put off the object reads nothing.

Frames: the belt frame ``bin`` of ``belt_003`` (x along the motion, z up); objects lie flat,
their centres drawn so their footprints do not touch (a disc test with a 15 mm gap), inside
``SORT_REGION_M`` where both cameras of ``rig("faibish")`` see them. Metres, radians; numpy
float64 host draws, deterministic per PRNG key.
"""

import dataclasses

import numpy as np

from ..errors import InputError
from ._pile import _rng
from ._scene import TEXTURES, Scene, belt_003, make_scene, pad_scene

SORT_CLASSES = ("office", "newsprint", "magazine", "cardboard", "nonpaper")
"""Class names in label order (A..E)."""
PAPER_LABELS = (0, 1, 2, 3)
"""Labels of the paper grades (A..D)."""
SORT_REGION_M = ((-0.42, 0.42), (-0.24, 0.24))
"""Where object centres are drawn on the belt (x range, y range; m, belt frame)."""
PROBE_PAD_SPACING_M = 0.04
"""Distance between the probe's two pads (m), along the object's long side."""
PROBE_PAD_RADIUS_M = 0.006
"""Pad radius (m): a pad counts as on the object when its whole disc is."""


@dataclasses.dataclass(frozen=True)
class Material:
    """One kind of object (``SORT_MATERIALS``).

    Fields:
        cls: class label (index into ``SORT_CLASSES``).
        texture: ``TEXTURES`` name. albedo: RGB, or None for a random colour per object.
        specular, shininess: the gloss. sheets: (min, max) sheet count of a pile, or None
            for a solid object; thickness_m: one sheet's thickness (piles) or (min, max) of a
            solid object (m). side_m: (min, max) side length (m), long and short drawn
            independently. speed_m_s: (min, max) through-thickness speed of sound, or None
            (no reading). weight: relative frequency within the class.
    """

    cls: int
    texture: str
    albedo: tuple | None
    specular: float
    shininess: float
    sheets: tuple | None
    thickness_m: float | tuple
    side_m: tuple
    speed_m_s: tuple | None
    weight: float = 1.0


SORT_MATERIALS = {
    "office": Material(0, "paper", (0.88, 0.88, 0.85), 0.03, 10.0, (1, 50), 1.0e-4,
                       (0.10, 0.26), (1400.0, 1800.0), 3.0),
    "book": Material(0, "paper", (0.80, 0.80, 0.76), 0.05, 10.0, None, (0.008, 0.030),
                     (0.12, 0.22), (1400.0, 1800.0), 1.0),
    "newsprint": Material(1, "newsprint", (0.70, 0.69, 0.63), 0.02, 8.0, (1, 30), 7.0e-5,
                          (0.14, 0.26), (1400.0, 1800.0)),
    "magazine": Material(2, "magazine", None, 0.35, 40.0, (1, 60), 6.0e-5, (0.12, 0.24),
                         (1400.0, 1800.0)),
    "cardboard": Material(3, "cardboard", (0.55, 0.40, 0.24), 0.02, 8.0, None, (0.002, 0.006),
                          (0.10, 0.26), (600.0, 900.0)),
    "film": Material(4, "plastic", None, 0.5, 60.0, None, (2.0e-5, 6.0e-5), (0.08, 0.22),
                     (2000.0, 2500.0)),
    "metal": Material(4, "metal", (0.55, 0.56, 0.58), 0.8, 120.0, None, (3.0e-4, 1.5e-3),
                      (0.06, 0.18), (5000.0, 6300.0)),
    "cloth": Material(4, "cloth", (0.07, 0.07, 0.09), 0.0, 5.0, None, (0.001, 0.004),
                      (0.10, 0.22), None),
    "wood": Material(4, "wood", (0.62, 0.46, 0.30), 0.05, 15.0, None, (0.004, 0.012),
                     (0.08, 0.20), (1100.0, 1500.0)),
}  # fmt: skip
"""Material name -> ``Material`` (module docstring for the readings)."""


_SORT_TEXTURES = tuple(sorted({TEXTURES[m.texture] for m in SORT_MATERIALS.values()}))


@dataclasses.dataclass(frozen=True)
class SortObjects:
    """Objects drawn for the sorting world (n objects, numpy).

    Fields:
        material: (n,) material names. label: (n,) int class labels. paper: (n,) bool.
        size_m: (n, 3) length (long side), width, thickness (m). sheets: (n,) int sheet
            count (0 for a solid object). speed_m_s: (n,) float, NaN for no reading.
        albedo: (n, 3). specular, shininess: (n,). tex_params: (n, 4).
    """

    material: np.ndarray
    label: np.ndarray
    paper: np.ndarray
    size_m: np.ndarray
    sheets: np.ndarray
    speed_m_s: np.ndarray
    albedo: np.ndarray
    specular: np.ndarray
    shininess: np.ndarray
    tex_params: np.ndarray

    def __len__(self) -> int:
        return len(self.label)


def sort_objects(key, n: int, *, classes=None) -> SortObjects:
    """Draw ``n`` objects: a class uniformly from ``classes``, then a material of that class
    by its ``weight``, then its size, thickness, colour and speed of sound.

    Args:
        key: PRNG key (host draws); same key, same objects.
        n: number of objects (>= 1).
        classes: class labels to draw from (default all of ``SORT_CLASSES``).

    Returns:
        SortObjects. Raises InputError on n < 1 or an unknown class.
    """
    if not isinstance(n, int | np.integer) or n < 1:
        raise InputError(f"sort_objects: n must be an integer >= 1; got {n!r}")
    classes = tuple(range(len(SORT_CLASSES))) if classes is None else tuple(classes)
    bad = [c for c in classes if c not in range(len(SORT_CLASSES))]
    if bad or not classes:
        raise InputError(f"sort_objects: unknown classes {bad}; labels are 0..4 {SORT_CLASSES}")
    rng = _rng(key)
    names, size, sheets, speed, alb, spec, shin = [], [], [], [], [], [], []
    for _ in range(n):
        c = classes[rng.integers(len(classes))]
        mats = [m for m, v in SORT_MATERIALS.items() if v.cls == c]
        w = np.array([SORT_MATERIALS[m].weight for m in mats])
        name = mats[rng.choice(len(mats), p=w / w.sum())]
        m = SORT_MATERIALS[name]
        lw = np.sort(rng.uniform(*m.side_m, 2))[::-1]
        if m.sheets is None:
            k, t = 0, rng.uniform(*m.thickness_m)
        else:
            k = int(rng.integers(m.sheets[0], m.sheets[1] + 1))
            t = k * m.thickness_m
        names.append(name)
        size.append([lw[0], lw[1], t])
        sheets.append(k)
        speed.append(np.nan if m.speed_m_s is None else rng.uniform(*m.speed_m_s))
        alb.append(rng.uniform(0.15, 0.9, 3) if m.albedo is None else m.albedo)
        spec.append(m.specular)
        shin.append(m.shininess)
    label = np.array([SORT_MATERIALS[m].cls for m in names], dtype=np.int32)
    return SortObjects(
        material=np.array(names),
        label=label,
        paper=np.isin(label, PAPER_LABELS),
        size_m=np.array(size),
        sheets=np.array(sheets, dtype=np.int32),
        speed_m_s=np.array(speed),
        albedo=np.array(alb, dtype=np.float64),
        specular=np.array(spec),
        shininess=np.array(shin),
        tex_params=rng.uniform(-1, 1, (n, 4)),
    )


@dataclasses.dataclass(frozen=True)
class SortFrame:
    """One frame's layout: which objects lie where on the belt.

    Fields:
        index: (k,) indices into the SortObjects. T_belt_obj: (k, 4, 4) poses in the belt
            frame (m; the object frame's origin at the box centre, z up). scene: the Scene
            (base frame) the renderer takes: slot j < k is object ``index[j]`` (mask value
            j + 1), padded to ``per_frame`` slots, every frame with the same texture set.
    """

    index: np.ndarray
    T_belt_obj: np.ndarray
    scene: Scene


def sort_frames(key, objects: SortObjects, *, per_frame: int = 4, shift_m: float = 0.0):
    """Lay the objects out on the belt, ``per_frame`` at a time (the last frame may hold
    fewer), each with a random yaw and a centre in ``SORT_REGION_M`` whose footprint disc
    keeps 15 mm from the others' (drawn again up to 200 times; a frame that cannot fit an
    object moves it to the next frame).

    Args:
        key: PRNG key; objects: ``sort_objects``'s draw; per_frame: objects per frame (>= 1);
        shift_m: every centre moved by this along the belt's x (m), e.g. belt travel.

    Returns:
        list of SortFrame, every object in exactly one frame, in order.
    """
    if not isinstance(per_frame, int | np.integer) or per_frame < 1:
        raise InputError(f"sort_frames: per_frame must be an integer >= 1; got {per_frame!r}")
    rng = _rng(key)
    belt = belt_003()
    (x0, x1), (y0, y1) = SORT_REGION_M
    frames, todo = [], list(range(len(objects)))
    while todo:
        idx, centres, T = [], [], []
        for i in list(todo):
            if len(idx) == per_frame:
                break
            L, W, t = objects.size_m[i]
            r = 0.5 * np.hypot(L, W)
            for _ in range(200):
                p = np.array([rng.uniform(x0, x1), rng.uniform(y0, y1)])
                if all(np.linalg.norm(p - q) >= r + rq + 0.015 for q, rq in centres):
                    break
            else:
                if idx:
                    continue  # try it in the next frame
                p = np.array([0.5 * (x0 + x1), 0.5 * (y0 + y1)])
            yaw = rng.uniform(-np.pi, np.pi)
            c, s = np.cos(yaw), np.sin(yaw)
            Tb = np.eye(4)
            Tb[:3, :3] = [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
            Tb[:3, 3] = [p[0] + shift_m, p[1], t / 2]
            idx.append(i)
            centres.append((p, r))
            T.append(Tb)
            todo.remove(i)
        idx = np.array(idx)
        T = np.array(T)
        o = objects
        scene = make_scene(
            np.einsum("ij,njk->nik", np.asarray(belt.T), T),
            o.size_m[idx],
            bin=belt,
            albedo=o.albedo[idx],
            texture=[TEXTURES[SORT_MATERIALS[m].texture] for m in o.material[idx]],
            tex_params=o.tex_params[idx],
            specular=o.specular[idx],
            shininess=o.shininess[idx],
        )
        # one compiled render for every frame: the same slot count and texture set
        scene = dataclasses.replace(pad_scene(scene, per_frame), textures_used=_SORT_TEXTURES)
        frames.append(SortFrame(index=idx, T_belt_obj=T, scene=scene))
    return frames


def pads_on_object(p_pick_obj, yaw_err_rad, size_m) -> bool:
    """Whether both probe pads lie on the object's top face.

    Args:
        p_pick_obj: (2,) the probe's centre in the object frame (m; x along the long side).
        yaw_err_rad: the probe's line turned this far from the object's long side (rad).
        size_m: (3,) the object's size (m).

    Returns:
        True when both pad discs (``PROBE_PAD_RADIUS_M``) lie inside the L x W rectangle.
    """
    d = 0.5 * PROBE_PAD_SPACING_M * np.array([np.cos(yaw_err_rad), np.sin(yaw_err_rad)])
    half = 0.5 * np.asarray(size_m[:2]) - PROBE_PAD_RADIUS_M
    p = np.asarray(p_pick_obj, dtype=np.float64)
    return bool(np.all(np.abs(p + d) <= half) and np.all(np.abs(p - d) <= half))


def probe_reads(
    key,
    thickness_m: float,
    speed_m_s: float,
    *,
    on_object: bool = True,
    n: int = 10,
    noise_ns: float = 1.0,
    outlier_p: float = 0.15,
    outlier_ns: tuple = (20.0, 120.0),
) -> np.ndarray:
    """``n`` ultrasonic delay reads (ns) through an object, in time order (2 Hz).

    Args:
        key: PRNG key; same key, same reads.
        thickness_m: object thickness (m); speed_m_s: through-thickness speed (m/s), NaN for
            a material that passes no pulse (every read NaN).
        on_object: both pads on the object (``pads_on_object``); False: every read NaN.
        n: reads (the paper's 10). noise_ns: Gaussian read noise (ns).
        outlier_p: probability of an impulse (a coupling drop-out or an echo) per read;
            outlier_ns: its size range (ns), added with a random sign.

    Returns:
        (n,) float64 ns (NaN where no reading).
    """
    rng = _rng(key)
    true = thickness_m / speed_m_s * 1e9 if on_object else np.nan
    x = true + rng.normal(0.0, noise_ns, n)
    hit = rng.random(n) < outlier_p
    x = x + hit * rng.choice([-1.0, 1.0], n) * rng.uniform(*outlier_ns, n)
    return np.where(np.isfinite(true), np.maximum(x, 0.0), np.nan)
