"""The host side of the stereo top-face locator: options, candidates, matches, regions.

``binjax.pick.locate_top_face`` (JAX) and the runtime's ``stereo_plane`` pipeline (numpy +
OpenCV, no JAX) run the same locator; what is not arithmetic is here, once, for both:
the options (``LocateOptions``, and their JSON form for export bundles), the candidate
rectangles (gray levels, then the depth-layer fallback), the masked matches inside them
(``match_sift`` with the caller's sub-pixel ``refiner``, or dense SGBM), each match's
candidate, and each candidate's plane-fit input (padded points, weights and RANSAC draws).
The arithmetic after it (Eq. 1, the plane fits, the corner rays, eq. 2-3) is JAX in
``binjax.stereo`` / ``binjax.pick`` and numpy in the runtime, held together by a parity test.
"""

import dataclasses
from typing import NamedTuple

import cv2
import numpy as np

from ..errors import InputError
from ._candidates import Candidate, CandidateOptions, find_candidates, find_candidates_depth
from ._refine import refine_disparities_np
from ._sift import StereoMatches, match_sgbm, match_sift

#: RANSAC hypotheses per plane fit (``binjax.stereo.fit_plane_robust``'s ``n_hypotheses``)
N_HYPOTHESES = 256


@dataclasses.dataclass(frozen=True, kw_only=True)
class LocateOptions:
    """Settings of ``locate_top_face`` (immutable; defaults for 640 x 480 bin images).

    Fields:
        candidates: ``CandidateOptions`` of the rectangle search (left image).
        max_per_region: SIFT keypoints kept per candidate region (paper 002: about 100).
        ratio: Lowe's ratio of the matching.
        scale_rule: ``"layer"`` or ``"octave"``, the two readings of 002's "less than a
            single step" (``binjax.stereo.match_sift``).
        band_px: epipolar band of the rectified rows (px).
        min_points: matches a face needs before its plane is fitted (>= 3).
        plane_threshold_m: RANSAC inlier distance (m).
        weights: eq. 2's ``(delta, rho, lambda)`` for distance, orientation and scale
            (``binjax.pick.fit_cost_weights`` fits them; the default favours the nearest
            face, i.e. the topmost under a camera looking down).
        distance: ``"camera"`` or ``"height"`` (``cost_terms``).
        seed: RANSAC's seed: candidate k's triples come from ``plane_draws(seed, k)``
            (numpy's PCG64, so the JAX locator and the runtime's twin draw the same).
        method: ``"sift"`` (002's sparse masked SIFT) or ``"sgbm"`` (dense
            ``cv2.StereoSGBM`` inside the candidates: for faces with little texture).
        depth_range_m: ``(near, far)`` depths searched by ``"sgbm"`` (m, camera 0), mapped to
            disparities ``f b / z``.
        max_points: at most this many dense matches per face enter the plane fit (evenly
            subsampled; ``"sgbm"`` only).
        depth_fallback: when no gray level gives a candidate, look for them in the height
            layers (``depth_levels_px``) of a dense SGBM disparity map over ``depth_range_m``
            (``find_candidates_depth``; binjax's fallback, not paper 002's step 1), then go
            on with ``method``'s matches inside them.
        layer_m: the height step between those layers (m; about half an object's height).
        min_face_m: a face whose shorter side (``Face.sides_m``, at its fitted plane) is
            below this is not picked (m; e.g. the suction cup's diameter: a sliver of a
            face, or a strip of the bin's rim, cannot hold it). 0: no such rule.
    """

    candidates: CandidateOptions = dataclasses.field(default_factory=CandidateOptions)
    max_per_region: int = 100
    ratio: float = 0.8
    scale_rule: str = "layer"
    band_px: float = 1.0
    min_points: int = 6
    plane_threshold_m: float = 0.002
    weights: tuple[float, float, float] = (0.6, 0.2, 0.2)
    distance: str = "camera"
    seed: int = 0
    method: str = "sift"
    depth_range_m: tuple[float, float] = (0.25, 1.5)
    max_points: int = 512
    depth_fallback: bool = True
    layer_m: float = 0.012
    min_face_m: float = 0.0

    def to_json(self) -> dict:
        """The options as JSON types (tuples as lists), for a bundle's pipeline config."""
        d = dataclasses.asdict(self)
        d["candidates"] = {k: (list(v) if isinstance(v, tuple) else v)
                           for k, v in d["candidates"].items()}  # fmt: skip
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()}

    @classmethod
    def from_json(cls, d: dict) -> "LocateOptions":
        """Options from ``to_json``'s dict; unknown keys raise InputError naming them."""
        if not isinstance(d, dict):
            raise InputError(f"locate options must be a JSON object, got {type(d).__name__}")
        names = {f.name for f in dataclasses.fields(cls)}
        cnames = {f.name for f in dataclasses.fields(CandidateOptions)}
        c = d.get("candidates", {})
        bad = sorted(set(d) - names) + sorted(f"candidates.{k}" for k in set(c) - cnames)
        if bad:
            raise InputError(f"unknown locate option(s): {', '.join(bad)}")
        tup = lambda v: tuple(v) if isinstance(v, list) else v  # noqa: E731
        cand = CandidateOptions(**{k: tup(v) for k, v in c.items()})
        rest = {k: tup(v) for k, v in d.items() if k != "candidates"}
        return cls(candidates=cand, **rest)


class HostStage(NamedTuple):
    """What ``candidates_and_matches`` found in one rectified pair (numpy).

    Fields:
        candidates: list of ``Candidate`` (left rectified image), largest first.
        labels: (H, W) int32, ``k + 1`` inside candidate k (smaller ones on top), 0 elsewhere.
        matches: ``StereoMatches`` inside the candidates, or None when there is no candidate.
    """

    candidates: list
    labels: np.ndarray
    matches: StereoMatches | None


def check_locate_input(left, right, opt: "LocateOptions") -> tuple[np.ndarray, np.ndarray]:
    """The pair as numpy arrays; InputError unless two uint8 (H, W) images of one size and
    ``min_points >= 3``."""
    a, b = np.asarray(left), np.asarray(right)
    if a.ndim != 2 or a.dtype != np.uint8 or a.shape != b.shape or b.dtype != np.uint8:
        raise InputError(
            f"locate_top_face: expected two uint8 (H, W) gray images of one size, got"
            f" {a.dtype} {a.shape} and {b.dtype} {b.shape}"
        )
    if opt.min_points < 3:
        raise InputError(f"min_points must be >= 3 (a plane needs 3 points), got {opt.min_points}")
    return a, b


def match_pair(left, right, mask, fb: float, opt: LocateOptions, *, refiner=refine_disparities_np):
    """``opt.method``'s matches of the pair inside ``mask``: masked SIFT (with ``refiner``)
    or dense SGBM over ``opt.depth_range_m`` (disparities ``f b / z``, ``fb`` in px m)."""
    if opt.method == "sift":
        return match_sift(
            left,
            right,
            mask_left=mask,
            max_per_region=opt.max_per_region,
            ratio=opt.ratio,
            scale_rule=opt.scale_rule,
            band_px=opt.band_px,
            refiner=refiner,
        )
    if opt.method != "sgbm":
        raise InputError(f"method must be 'sift' or 'sgbm', got {opt.method!r}")
    near, far = opt.depth_range_m
    if not 0 < near < far:
        raise InputError(f"depth_range_m must be (near, far) with 0 < near < far, got {near, far}")
    lo = int(np.floor(fb / far))
    num = int(np.ceil(fb / near)) - lo + 1
    return match_sgbm(left, right, mask=mask, min_disparity=lo, num_disparities=num)


def depth_candidates(left, right, fb: float, opt: LocateOptions) -> list[Candidate]:
    """``find_candidates_depth`` on the dense SGBM disparities of the pair, kept where the
    left image is on the objects' side of Otsu's level (``candidates.polarity``: the bin,
    its rim and the table drop out, so the top layer is the objects')."""
    _, obj = cv2.threshold(left, 0, 1, cv2.THRESH_BINARY | cv2.THRESH_OTSU)
    obj = obj.astype(bool) if opt.candidates.polarity == "bright" else ~obj.astype(bool)
    m = match_pair(left, right, obj, fb, dataclasses.replace(opt, method="sgbm"))
    if len(m.disparity) == 0:
        return []
    disp = np.full(left.shape, np.nan)
    ij = np.rint(m.q_left).astype(int)
    disp[ij[:, 1], ij[:, 0]] = m.disparity
    return find_candidates_depth(disp, levels_px=depth_levels_px(m.disparity, fb, opt),
                                 options=opt.candidates)  # fmt: skip


def depth_levels_px(disparity: np.ndarray, fb: float, opt: LocateOptions) -> np.ndarray:
    """The depth fallback's disparity levels (px): one every ``opt.layer_m`` of depth from
    the nearest matches (the 99.5th percentile disparity ``d_top``) to the far end of
    ``opt.depth_range_m``: ``fb / (fb / d_top + k layer_m)``, k = 1, 2, ... Layers of one
    height at every distance: steps of one disparity, sized at the nearest match, are too
    coarse farther down (with a bin's rim in view, 12 mm at the rim was 30 mm at the
    blocks', and no layer split a block from the one under it)."""
    z_top = fb / float(np.percentile(disparity, 99.5))
    n = max(int(np.floor((float(opt.depth_range_m[1]) - z_top) / opt.layer_m)), 1)
    return fb / (z_top + opt.layer_m * np.arange(1, n + 1))


def candidates_and_matches(
    left: np.ndarray, right: np.ndarray, fb: float, opt: LocateOptions, *,
    refiner=refine_disparities_np,
) -> HostStage:  # fmt: skip
    """Steps 1-2 of the locator: candidates (gray levels, then the depth fallback) and the
    matches inside them.

    Args:
        left, right: (H, W) uint8 rectified images (``check_locate_input``).
        fb: ``f * baseline`` of the rectified pair (px m).
        opt: ``LocateOptions``.
        refiner: the sub-pixel step of ``match_sift`` (numpy here; JAX from binjax.pick).

    Returns:
        ``HostStage``.
    """
    cands = find_candidates(left, options=opt.candidates)
    if not cands and opt.depth_fallback:
        cands = depth_candidates(left, right, fb, opt)
    labels = np.zeros(left.shape, np.int32)
    for k in range(len(cands) - 1, -1, -1):  # largest first: smaller ones on top
        labels[cands[k].mask] = k + 1
    if not cands:
        return HostStage(cands, labels, None)
    return HostStage(cands, labels, match_pair(left, right, labels > 0, fb, opt, refiner=refiner))


def match_regions(labels: np.ndarray, q_left: np.ndarray, ok: np.ndarray) -> np.ndarray:
    """(N,) int the candidate of each match (its rounded left pixel's label - 1; -1 outside
    every candidate or where ``ok`` (N,) bool is False)."""
    H, W = labels.shape
    ij = np.clip(np.rint(q_left).astype(int), 0, [W - 1, H - 1]).reshape(-1, 2)
    return np.where(np.asarray(ok, bool), labels[ij[:, 1], ij[:, 0]] - 1, -1)


def plane_draws(seed: int, k: int, *, n: int = N_HYPOTHESES) -> np.ndarray:
    """(n, 3) float64 uniform [0, 1) draws choosing candidate k's RANSAC triples."""
    return np.random.default_rng([int(seed), int(k)]).random((int(n), 3))


def _pad(n: int) -> int:
    size = 32
    while size < n:
        size *= 2
    return size


def plane_input(points: np.ndarray, region: np.ndarray, k: int, opt: LocateOptions):
    """Candidate k's plane-fit input: its points (at most ``opt.max_points``, evenly
    subsampled) padded to a power of two >= 32 with weight-0 copies (one compiled fit per
    size), their weights and its RANSAC draws.

    Returns:
        ``(p (S, 3) float64 m, w (S,) float64, draws (N_HYPOTHESES, 3) float64)``.
    """
    idx = np.flatnonzero(region == k)
    if len(idx) > opt.max_points:
        idx = idx[np.linspace(0, len(idx) - 1, opt.max_points).astype(int)]
    p = np.asarray(points, np.float64)[idx]
    size = _pad(len(p))
    w = np.r_[np.ones(len(p)), np.zeros(size - len(p))]
    p = np.r_[p, np.repeat(p[:1], size - len(p), axis=0)]
    return p, w, plane_draws(opt.seed, k)
