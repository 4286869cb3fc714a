"""The pick pipeline of the runtime: stereo pair -> pick pose in the robot base frame."""

import math
import time

import numpy as np

from ..base import tool_pose
from ..errors import InputError
from ._bundle import Bundle
from ._camera_np import unproject_to_depth_np
from ._pipelines import COLOUR_KINDS, get_pipeline
from ._uncertainty import pick_sigma_mm


def check_envelope(
    T_base_tool: np.ndarray,
    box_min_m,
    box_max_m,
    *,
    approach_height_m: float,
    max_tilt_rad: float = 0.0,
) -> str | None:
    """Why a pick pose may not be sent (None when it may).

    The envelope is the bin's box in the base frame. The pick point must lie in the box; the
    approach point, ``approach_height_m`` back from the pick along the tool's -z (straight up
    for a vertical pick), must lie in the box raised by that height; the tool z axis must
    point down into the bin within ``max_tilt_rad`` of base -z (+1e-6 rad).

    Args:
        T_base_tool: (4, 4) float64 pose (m).
        box_min_m, box_max_m: (3,) float64 box corners, base frame (m).
        approach_height_m: m.
        max_tilt_rad: the largest tilt of the tool axis from vertical (rad; the bundle's
            ``safety.max_tilt_rad``, default 0: vertical picks only).

    Returns:
        None, or a reason string starting with ``nan`` / ``outside_envelope`` / ``tilted``.
    """
    T = np.asarray(T_base_tool, dtype=np.float64)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        return "nan: the pose has NaN or infinite entries (or is not 4 x 4)"
    R = T[:3, :3]
    if np.abs(R.T @ R - np.eye(3)).max() > 1e-9 or abs(np.linalg.det(R) - 1.0) > 1e-9:
        return "nan: the pose's rotation is not orthonormal"
    p = T[:3, 3]
    lo, hi = np.asarray(box_min_m), np.asarray(box_max_m)
    for i, ax in enumerate("xyz"):
        if not lo[i] <= p[i] <= hi[i]:
            return (
                f"outside_envelope: {ax} = {1000 * p[i]:.1f} mm is outside"
                f" [{1000 * lo[i]:.1f}, {1000 * hi[i]:.1f}] mm (base frame)"
            )
    tilt = math.acos(min(max(-T[2, 2], -1.0), 1.0))
    if tilt > max_tilt_rad + 1e-6:
        return (
            f"tilted: the tool z axis is {math.degrees(tilt):.1f} deg from straight down;"
            f" the bundle allows {math.degrees(max_tilt_rad):.1f} deg (safety.max_tilt_rad)"
        )
    app = p - approach_height_m * T[:3, 2]
    hi_app = hi + np.array([0.0, 0.0, approach_height_m])
    for i, ax in enumerate("xyz"):
        if not lo[i] - 1e-12 <= app[i] <= hi_app[i] + 1e-12:
            return (
                f"outside_envelope: the approach point's {ax} = {1000 * app[i]:.1f} mm is"
                f" outside [{1000 * lo[i]:.1f}, {1000 * hi_app[i]:.1f}] mm"
            )
    return None


#: how far in the future a capture time may lie (s): clock skew between camera and host
MAX_CLOCK_SKEW_S = 0.5


class Picker:
    """Runs a bundle's pipeline on stereo pairs and turns the result into a safe pick.

    SYNOPSIS
        picker = Picker(read_bundle("bundle.zip"))
        pick = picker.pick(left, right, capture_time=time.time())
        if pick["ok"]: send(pick["T_base_tool"])   # else pick["reason"] says why

    Args:
        bundle: a verified Bundle.
        max_age_s: refuse images older than this (s); default the manifest's
            ``safety.max_age_s``; ``math.inf`` to replay recorded images.
        locate: override the pipeline function (tests); default the registry's for the
            bundle's ``pipeline.kind``.
        max_skew_s: refuse images stamped more than this in the future (s; clock skew
            between the camera and this host).
    """

    def __init__(
        self,
        bundle: Bundle,
        *,
        max_age_s: float | None = None,
        locate=None,
        max_skew_s: float = MAX_CLOCK_SKEW_S,
    ):
        self.bundle = bundle
        self.locate = locate or get_pipeline(bundle.kind)
        self.max_age_s = float(bundle.safety["max_age_s"] if max_age_s is None else max_age_s)
        self.max_skew_s = float(max_skew_s)
        self.T_base_cam0 = bundle.transforms["T_base_cam0"]
        self.colour = bundle.kind in COLOUR_KINDS
        belt = bundle.config.get("belt") if isinstance(bundle.config, dict) else None
        self.belt_v = None
        self.lead_s = 0.0
        if belt:
            try:
                v = np.asarray(belt["velocity_m_s"], np.float64).reshape(3)
                self.lead_s = float(belt.get("lead_s", 0.0))
            except (KeyError, TypeError, ValueError) as err:
                raise InputError(
                    "pipeline.config.belt must be {'velocity_m_s': [vx, vy, vz] (m/s, base"
                    f" frame), 'lead_s': s}}; got {belt!r}"
                ) from err
            if not (np.all(np.isfinite(v)) and math.isfinite(self.lead_s) and self.lead_s >= 0):
                raise InputError(f"pipeline.config.belt: finite velocity and lead_s >= 0; {belt}")
            self.belt_v = v

    def valid_until(self, p_base, t_pose: float) -> float:
        """The last time (s, epoch) the belt keeps a point that is at ``p_base`` at
        ``t_pose`` inside the envelope's box (``inf`` without a belt or at rest)."""
        if self.belt_v is None:
            return math.inf
        t = math.inf
        lo, hi = self.bundle.box_min_m, self.bundle.box_max_m
        for i in range(3):
            v = self.belt_v[i]
            if v > 0:
                t = min(t, t_pose + (hi[i] - p_base[i]) / v)
            elif v < 0:
                t = min(t, t_pose + (lo[i] - p_base[i]) / v)
        return t

    def pick_from_location(self, loc: dict, *, dt_s: float = 0.0) -> dict:
        """Pose from a pipeline result without the age check: the pipeline's own
        ``T_base_tool`` when it gives one (a located face), else the vertical pick at
        ``centroid_px`` and depth ``z_m``; moved ``dt_s`` along the belt (a bundle with
        ``pipeline.config.belt``) before the envelope check.

        Args:
            loc: the pipeline's result dict.
            dt_s: seconds from the capture to the time the pose is for (s).

        Returns:
            dict with ``ok``, ``reason``, ``T_base_tool`` ((4, 4) nested list, m) or None,
            ``p_base_m`` ((3,) list) or None, ``yaw_rad``.
        """
        out = {"ok": False, "reason": None, "T_base_tool": None, "p_base_m": None, "yaw_rad": None}
        if not loc.get("found"):
            out["reason"] = f"not_found: {loc.get('reason') or 'no object'}"
            return out
        if loc.get("T_base_tool") is not None:
            return self._checked(out, self._moved(loc["T_base_tool"], dt_s))
        q, z = loc.get("centroid_px"), loc.get("z_m")
        try:
            q = np.asarray(q, dtype=np.float64).reshape(2)
            z = float(z)
        except (TypeError, ValueError):
            out["reason"] = "nan: the pipeline returned no centroid or depth"
            return out
        if not (np.all(np.isfinite(q)) and math.isfinite(z)) or z <= 0:
            out["reason"] = f"nan: the pipeline returned centroid {q.tolist()}, z {z}"
            return out
        cam0 = self.bundle.cameras[0]
        a = float(loc.get("angle_rad") or 0.0)
        d = 10.0 * np.array([math.cos(a), math.sin(a)])
        P = unproject_to_depth_np(cam0, np.stack([q, q - d, q + d]), z)
        R, t = self.T_base_cam0[:3, :3], self.T_base_cam0[:3, 3]
        Pb = P @ R.T + t
        axis = Pb[2] - Pb[1]
        yaw = math.atan2(axis[1], axis[0])
        yaw = (yaw + math.pi / 2) % math.pi - math.pi / 2  # the blob axis has no direction
        return self._checked(out, self._moved(tool_pose(Pb[0], yaw), dt_s), yaw)

    def _moved(self, T, dt_s: float):
        if self.belt_v is None or dt_s == 0.0:
            return T
        try:
            T = np.array(T, dtype=np.float64).reshape(4, 4)
        except (TypeError, ValueError):
            return T  # _checked says why
        T[:3, 3] += dt_s * self.belt_v
        return T

    def _checked(self, out: dict, T, yaw: float | None = None) -> dict:
        try:
            T = np.asarray(T, dtype=np.float64).reshape(4, 4)
        except (TypeError, ValueError):
            out["reason"] = "nan: the pipeline returned a pose that is not 4 x 4"
            return out
        s = self.bundle.safety
        why = check_envelope(
            T,
            self.bundle.box_min_m,
            self.bundle.box_max_m,
            approach_height_m=float(s["approach_height_m"]),
            max_tilt_rad=float(s.get("max_tilt_rad", 0.0)),
        )
        if why is None or not why.startswith("nan"):
            yaw = math.atan2(T[1, 0], T[0, 0]) if yaw is None else yaw
            out.update(T_base_tool=T.tolist(), p_base_m=T[:3, 3].tolist(), yaw_rad=yaw)
        if why is None and self.bundle.uncertainty is not None:
            sig = pick_sigma_mm(self.bundle.uncertainty, T[:3, 3])
            out["sigma_mm"] = sig
            tol = float(s["max_sigma_mm"])
            if not sig <= tol:
                why = (
                    f"uncertain: the pick's 1-sigma is {sig:.2f} mm (worst direction), over the"
                    f" gripper's tolerance {tol:.2f} mm (safety.max_sigma_mm)"
                )
        out["ok"], out["reason"] = why is None, why
        return out

    def pick(
        self, left: np.ndarray, right: np.ndarray, *, capture_time: float, now: float | None = None
    ) -> dict:
        """Run the pipeline on one stereo pair and return a pick (or why there is none).

        Args:
            left, right: uint8 (H, W) gray images from camera 0 and camera 1 ((H, W, 3)
                BGR for a colour kind, ``Picker.colour``).
            capture_time: when the pair was taken (s since the epoch, UTC).
            now: the current time (default ``time.time()``), for the age check and the
                belt: with ``pipeline.config.belt`` the pose is the object's at
                ``pose_time = now + belt.lead_s``, moved along the belt from its place at
                the capture, and checked against the envelope there.

        Returns:
            dict: ``ok`` (bool), ``reason`` (None or why not: ``not_found: ...``, ``nan: ...``,
            ``outside_envelope: ...``, ``tilted: ...``, ``uncertain: ...`` (the bundle's
            sigma map puts the pick's 1-sigma over ``safety.max_sigma_mm``),
            ``stale_image: ...``, ``future_image: ...``), ``sigma_mm`` (with a sigma map),
            ``T_base_tool`` ((4, 4) list,
            tool z down, m, base frame), ``p_base_m``, ``yaw_rad``, ``capture_time``,
            ``age_s``, ``objects_remaining`` (the pipeline's estimate, or the other segmented
            regions), ``locate`` (the pipeline's raw result); with a belt also
            ``pose_time`` (s, epoch), ``belt_velocity_m_s`` ((3,) base frame) and
            ``valid_until`` (s, epoch: when the tracked point leaves the envelope's box;
            None if never).
        """
        loc = self._locate(left, right)
        return self._record(loc, capture_time, now)

    def pick_all(
        self, left: np.ndarray, right: np.ndarray, *, capture_time: float, now: float | None = None
    ) -> list[dict]:
        """Every pick of one stereo pair: one record per object the pipeline would pick
        (its ``objects`` with ``pick`` true, in its order; the ``sorting`` kind), else the
        one record of ``pick``. Each has ``object`` (the index in the pipeline's ``objects``,
        or None) and ``pick``'s fields; ``objects_remaining`` counts the picks after it.
        """
        loc = self._locate(left, right)
        objs = [(k, o) for k, o in enumerate(loc.get("objects") or []) if o.get("pick")]
        if not objs:
            return [self._record(loc, capture_time, now) | {"object": None}]
        out = []
        for n, (k, o) in enumerate(objs):
            one = {
                **loc,
                "found": True,
                "reason": None,
                "T_base_tool": o["T_base_tool"],
                "centroid_px": o.get("centroid_px"),
                "objects_remaining": len(objs) - n - 1,
            }
            rec = self._record(one, capture_time, now)
            rec["object"] = k
            rec["cells"] = o.get("cells")
            rec["label"] = o.get("label")
            out.append(rec)
        return out

    def _locate(self, left, right) -> dict:
        want_nd = 3 if self.colour else 2
        what = "uint8 (H, W, 3) BGR colour" if self.colour else "uint8 (H, W) gray"
        for name, img in (("left", left), ("right", right)):
            if (
                not isinstance(img, np.ndarray)
                or img.dtype != np.uint8
                or img.ndim != want_nd
                or (img.ndim == 3 and img.shape[2] != 3)
            ):
                raise InputError(
                    f"the {name} image must be a {what} array (pipeline kind {self.bundle.kind})"
                )
        if left.shape != right.shape:
            raise InputError(f"left {left.shape} and right {right.shape} images differ in size")
        want = tuple(self.bundle.cameras[0].imagersize)
        if left.shape[:2][::-1] != want:
            raise InputError(
                f"the images are {left.shape[:2][::-1]} (W, H) but the bundle's camera 0 is"
                f" calibrated for {want}; send full-size images of the calibrated cameras"
            )
        return self.locate(
            left,
            right,
            config=self.bundle.config,
            weights=self.bundle.weights,
            cameras=self.bundle.cameras,
            transforms=self.bundle.transforms,
        )

    def _record(self, loc: dict, capture_time: float, now: float | None) -> dict:
        now = time.time() if now is None else now
        t_pose = now + self.lead_s if self.belt_v is not None else float(capture_time)
        out = self.pick_from_location(loc, dt_s=t_pose - float(capture_time))
        if self.belt_v is not None:
            out["pose_time"] = t_pose
            out["belt_velocity_m_s"] = self.belt_v.tolist()
            p = out["p_base_m"]
            vu = math.inf if p is None else self.valid_until(np.asarray(p), t_pose)
            out["valid_until"] = vu if math.isfinite(vu) else None
        age = now - float(capture_time)
        n = loc.get("objects_remaining")
        if n is None:
            n = max(int(loc.get("n_blobs") or 0) - 1, 0) if loc.get("found") else 0
        out.update(capture_time=float(capture_time), age_s=age, objects_remaining=int(n))
        out["locate"] = {k: v for k, v in loc.items() if k != "features"}
        if out["ok"] and not age <= self.max_age_s:
            out["ok"] = False
            out["reason"] = f"stale_image: age {age:.3f} s > max_age_s {self.max_age_s:g} s"
        elif out["ok"] and not age >= -self.max_skew_s:
            out["ok"] = False
            out["reason"] = (
                f"future_image: captured {-age:.3f} s in the future (more than the"
                f" {self.max_skew_s:g} s clock skew allowed); check the camera's clock"
            )
        return out

    def self_test(self, *, rtol: float = 1e-6) -> dict:
        """Run the bundle's golden pair and compare with its expected pose.

        Args:
            rtol: relative tolerance on the pick point and rotation entries.

        Returns:
            dict ``{"ok": bool, "max_rel_err": float, "message": str}``.
        """
        g = self.bundle.golden
        loc = self.locate(
            g["left"],
            g["right"],
            config=self.bundle.config,
            weights=self.bundle.weights,
            cameras=self.bundle.cameras,
            transforms=self.bundle.transforms,
        )
        got = self.pick_from_location(loc)
        want = g["expected"].get("T_base_tool")
        if got["T_base_tool"] is None or want is None:
            ok = got["T_base_tool"] is None and want is None
            return {"ok": ok, "max_rel_err": None, "message": f"no pick: {got['reason']}"}
        a, b = np.asarray(got["T_base_tool"]), np.asarray(want, dtype=np.float64)
        err = float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-3)))
        return {"ok": err <= rtol, "max_rel_err": err, "message": f"max rel err {err:.3g}"}
