"""Flat sheets on a moving conveyor belt (Faibish et al., 003): paper, cardboard, plastic,
dark cloth and metal, with empty-belt reference frames first.

The belt is ``belt_003()``: its frame ``bin`` has x along the belt's motion, z up, origin on
the belt surface under the cameras. Sheets are thin boxes lying flat on the belt.
"""

import dataclasses

import jax
import numpy as np

from ..errors import InputError
from ._pile import _rng
from ._scene import TEXTURES, Scene, belt_003, make_scene, stack_scenes

# name: (texture, RGB albedo, specular, shininess, thickness range m, side range m)
MATERIALS = {
    "paper": ("paper", (0.86, 0.86, 0.82), 0.03, 10.0, (0.0002, 0.0005), (0.08, 0.21)),
    "cardboard": ("cardboard", (0.55, 0.40, 0.24), 0.02, 8.0, (0.002, 0.005), (0.08, 0.20)),
    "plastic": ("plastic", None, 0.5, 60.0, (0.0005, 0.002), (0.06, 0.16)),
    "cloth": ("cloth", (0.07, 0.07, 0.09), 0.0, 5.0, (0.001, 0.003), (0.08, 0.18)),
    "metal": ("metal", (0.55, 0.56, 0.58), 0.8, 120.0, (0.0005, 0.0015), (0.05, 0.14)),
}


@dataclasses.dataclass(frozen=True)
class ConveyorRun:
    """A conveyor sequence: one Scene per frame (stacked) and what is on the belt.

    Fields:
        scenes: batched Scene (leading axis = frame), the same sheet slots in every frame.
        materials: material name of each sheet slot.
        t_s: (frames,) time of each frame (s).
        reference: (frames,) bool, True for the empty-belt reference frames.
    """

    scenes: Scene
    materials: tuple[str, ...]
    t_s: np.ndarray
    reference: np.ndarray


def conveyor_run(
    key,
    *,
    n_frames: int = 50,
    n_reference: int = 3,
    speed_m_s: float = 0.10,
    dt_s: float = 0.5,
    spacing_m: float = 0.26,
    materials=tuple(MATERIALS),
) -> ConveyorRun:
    """Sheets of random materials passing under the cameras on a belt moving along +x.

    Args:
        key: PRNG key (host-side draws); same key, same run.
        n_frames: frames in total (>= 1), the first ``n_reference`` show the empty belt.
        n_reference: empty-belt reference frames (>= 0, < n_frames).
        speed_m_s: belt speed (m/s); dt_s: time between frames (s).
        spacing_m: distance between consecutive sheets' centres along the belt (m).
        materials: the material names drawn from (``MATERIALS``).

    Returns:
        ConveyorRun. Raises InputError on counts < 1 or unknown materials.
    """
    if not isinstance(n_frames, int | np.integer) or n_frames < 1:
        raise InputError(f"n_frames must be an integer >= 1; got {n_frames!r}")
    if not 0 <= n_reference < n_frames:
        raise InputError(f"n_reference must be in [0, n_frames); got {n_reference}")
    bad = [m for m in materials if m not in MATERIALS]
    if bad or not materials:
        raise InputError(f"unknown materials {bad}; choose from {sorted(MATERIALS)}")
    rng = _rng(key)
    belt = belt_003()
    step = speed_m_s * dt_s
    travel = step * (n_frames - n_reference)
    n_sheets = max(1, int(np.ceil((travel + 0.3) / spacing_m)))
    mats = tuple(str(rng.choice(list(materials))) for _ in range(n_sheets))
    sizes, alb, spec, shin, tex, prm, y0, yaw = [], [], [], [], [], [], [], []
    for m in mats:
        t_name, a, s, sh, thick, side = MATERIALS[m]
        lw = np.sort(rng.uniform(*side, 2))[::-1]
        sizes.append([lw[0], lw[1], rng.uniform(*thick)])
        alb.append(rng.uniform(0.15, 0.9, 3) if a is None else a)
        spec.append(s)
        shin.append(sh)
        tex.append(TEXTURES[t_name])
        prm.append(rng.uniform(-1, 1, 4))
        y0.append(rng.uniform(-0.08, 0.08))
        yaw.append(rng.uniform(-np.pi, np.pi))
    sizes = np.array(sizes)
    t_s = np.arange(n_frames) * dt_s
    scenes = []
    for i in range(n_frames):
        T = np.zeros((n_sheets, 4, 4))
        x = -0.25 - spacing_m * np.arange(n_sheets) + step * (i - n_reference)
        for j in range(n_sheets):
            c, s_ = np.cos(yaw[j]), np.sin(yaw[j])
            T_bin_obj = np.eye(4)
            T_bin_obj[:3, :3] = [[c, -s_, 0], [s_, c, 0], [0, 0, 1]]
            T_bin_obj[:3, 3] = [x[j], y0[j], sizes[j, 2] / 2]
            T[j] = belt.T @ T_bin_obj
        valid = (np.abs(x) < 0.9) & (i >= n_reference)
        scenes.append(
            make_scene(
                T,
                sizes,
                bin=belt,
                albedo=np.array(alb),
                texture=tex,
                tex_params=np.array(prm),
                specular=spec,
                shininess=shin,
                valid=valid,
            )  # fmt: skip
        )
    return ConveyorRun(
        scenes=stack_scenes(scenes),
        materials=mats,
        t_s=t_s,
        reference=np.arange(n_frames) < n_reference,
    )


def frame_scene(run: ConveyorRun, i: int) -> Scene:
    """Frame ``i``'s Scene of a ConveyorRun (unbatched)."""
    return jax.tree.map(lambda x: x[i], run.scenes)
