"""Time offsets between unsynchronised pose streams, and pose interpolation (SLERP).

Two pose streams of one rigid body pair, e.g. the robot's hand in its base (``T_base_hand``,
50 Hz) and a camera on that hand seen from a fixed target (``T_target_cam``, ~30 Hz), are
linked by ``T_base_hand(t) @ X = T_base_target @ T_target_cam(t)`` with an unknown hand-eye
``X``. Their relative motions over one time interval, ``A = T_hand(t1)^-1 T_hand(t2)`` and
``B = T_cam(t1)^-1 T_cam(t2)``, satisfy ``A X = X B``, so both rotate by the same angle:
the angular speed ``|omega(t)|`` of the two streams is the same function of time, whatever
``X`` and ``T_base_target`` are, and whether a stream is given as ``T_a_b`` or its inverse.
``estimate_time_offset`` finds the shift that makes them agree.

Arrays are numpy float64; times in seconds, translations in metres, angles in radians.
"""

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ..errors import InputError

_GOLDEN = (math.sqrt(5) - 1) / 2


# ------------------------------------------------------------------ quaternions (q_xyzw, numpy)


def _q_xyzw_from_R(R: np.ndarray) -> np.ndarray:
    """(N, 4) unit quaternions, scalar last, of rotation matrices (N, 3, 3) (Shepperd)."""
    R = np.asarray(R, dtype=np.float64)
    m00, m11, m22 = R[:, 0, 0], R[:, 1, 1], R[:, 2, 2]
    tr = m00 + m11 + m22
    cases = np.stack([tr, m00, m11, m22], axis=1)
    pick = np.argmax(cases, axis=1)
    q = np.empty((len(R), 4))
    r21, r12 = R[:, 2, 1], R[:, 1, 2]
    r02, r20 = R[:, 0, 2], R[:, 2, 0]
    r10, r01 = R[:, 1, 0], R[:, 0, 1]
    for case in range(4):
        k = pick == case
        if not k.any():
            continue
        if case == 0:
            s = 2 * np.sqrt(np.maximum(1 + tr[k], 0.0))
            q[k] = np.stack([(r21 - r12)[k] / s, (r02 - r20)[k] / s, (r10 - r01)[k] / s, s / 4], 1)
        elif case == 1:
            s = 2 * np.sqrt(np.maximum(1 + m00[k] - m11[k] - m22[k], 0.0))
            q[k] = np.stack([s / 4, (r01 + r10)[k] / s, (r02 + r20)[k] / s, (r21 - r12)[k] / s], 1)
        elif case == 2:
            s = 2 * np.sqrt(np.maximum(1 + m11[k] - m00[k] - m22[k], 0.0))
            q[k] = np.stack([(r01 + r10)[k] / s, s / 4, (r12 + r21)[k] / s, (r02 - r20)[k] / s], 1)
        else:
            s = 2 * np.sqrt(np.maximum(1 + m22[k] - m00[k] - m11[k], 0.0))
            q[k] = np.stack([(r02 + r20)[k] / s, (r12 + r21)[k] / s, s / 4, (r10 - r01)[k] / s], 1)
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def _R_from_q_xyzw(q_xyzw: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotation matrices of unit quaternions (N, 4), scalar last."""
    x, y, z, w = np.moveaxis(q_xyzw, -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def _continuous(q_xyzw: np.ndarray) -> np.ndarray:
    """Flip signs so consecutive quaternions have a non-negative dot product (shortest arcs)."""
    q = q_xyzw.copy()
    flip = np.sum(q[1:] * q[:-1], axis=1) < 0
    sign = np.concatenate([[1.0], np.where(np.cumsum(flip) % 2 == 1, -1.0, 1.0)])
    return q * sign[:, None]


def _angle_between(q1: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """Rotation angle (rad, in [0, pi]) of ``R1^T R2`` for quaternions (..., 4), scalar last."""
    v1, w1 = q1[..., :3], q1[..., 3:]
    v2, w2 = q2[..., :3], q2[..., 3:]
    w = np.abs(np.sum(q1 * q2, axis=-1))
    v = w1 * v2 - w2 * v1 - np.cross(v1, v2)
    return 2 * np.arctan2(np.linalg.norm(v, axis=-1), w)


def _slerp_q(t_query: np.ndarray, t: np.ndarray, q: np.ndarray):
    """SLERP of sign-continuous quaternions q (N, 4) at t (N,) to t_query (M,).

    Returns ``(q_query (M, 4), k (M,), s (M,), inside (M,))``: bracket index, fraction, and
    whether t_query lies in [t[0], t[-1]] (rows outside are NaN).
    """
    tq = np.asarray(t_query, dtype=np.float64)
    inside = (tq >= t[0]) & (tq <= t[-1])
    k = np.clip(np.searchsorted(t, tq, side="right") - 1, 0, len(t) - 2)
    s = (tq - t[k]) / (t[k + 1] - t[k])
    q0, q1 = q[k], q[k + 1]
    dot = np.clip(np.sum(q0 * q1, axis=1), -1.0, 1.0)
    omega = np.arccos(dot)
    small = omega < 1e-6
    so = np.where(small, 1.0, np.sin(omega))
    c0 = np.where(small, 1 - s, np.sin((1 - s) * omega) / so)
    c1 = np.where(small, s, np.sin(s * omega) / so)
    out = c0[:, None] * q0 + c1[:, None] * q1
    out /= np.linalg.norm(out, axis=1, keepdims=True)
    out[~inside] = np.nan
    return out, k, s, inside


def _check_stream(t, T, what: str) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(t, dtype=np.float64)
    T = np.asarray(T, dtype=np.float64)
    if t.ndim != 1 or T.shape != (len(t), 4, 4):
        raise InputError(
            f"{what}: times must be (N,) and poses (N, 4, 4); got {t.shape} and {T.shape}"
        )
    if len(t) < 2:
        raise InputError(f"{what}: need at least 2 poses to interpolate, got {len(t)}")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(T))):
        raise InputError(f"{what}: NaN or infinity in the times or poses; remove those poses")
    if np.any(np.diff(t) <= 0):
        raise InputError(
            f"{what}: times must be strictly increasing; sort the poses and drop duplicates"
        )
    return t, T


# ------------------------------------------------------------------ interpolation


def interpolate_poses(
    t_query: float | npt.ArrayLike,  # npt.ArrayLike admits no Python float under beartype
    t: npt.ArrayLike,
    T: npt.ArrayLike,
    *,
    outside: str = "nan",
) -> np.ndarray:
    """Poses ``T`` (N, 4, 4) sampled at times ``t`` (N,) s, interpolated at ``t_query`` (M,).

    Rotation: SLERP between the two bracketing samples (constant angular velocity along the
    shorter arc, ``R_k exp(s log(R_k^T R_k+1))``); translation: linear in time. Frames are
    kept (``T_a_b`` in, ``T_a_b`` out). t must be strictly increasing. A query exactly at a
    sample returns that sample (up to rounding).

    outside: what a query outside ``[t[0], t[-1]]`` gets: ``"nan"`` (default) a 4x4 of NaN,
    ``"raise"`` an InputError naming the first such time. No extrapolation.

    Returns (M, 4, 4) float64 (a scalar t_query gives (1, 4, 4)).
    """
    if outside not in ("nan", "raise"):
        raise InputError(f"outside must be 'nan' or 'raise', got {outside!r}")
    t, T = _check_stream(t, T, "interpolate_poses")
    tq = np.atleast_1d(np.asarray(t_query, dtype=np.float64))
    if tq.ndim != 1:
        raise InputError(f"t_query must be (M,) seconds, got shape {tq.shape}")
    q = _continuous(_q_xyzw_from_R(T[:, :3, :3]))
    q_out, k, s, inside = _slerp_q(tq, t, q)
    if outside == "raise" and not inside.all():
        bad = tq[~inside][0]
        raise InputError(
            f"time {float(bad)!r} s is outside the poses' range"
            f" [{float(t[0])!r}, {float(t[-1])!r}] s; no extrapolation: query inside the range,"
            " or pass outside='nan'"
        )
    out = np.tile(np.eye(4), (len(tq), 1, 1))
    out[:, :3, :3] = _R_from_q_xyzw(np.nan_to_num(q_out))
    out[:, :3, 3] = (1 - s)[:, None] * T[k, :3, 3] + s[:, None] * T[k + 1, :3, 3]
    out[~inside] = np.nan
    return out


# ------------------------------------------------------------------ time offset


@dataclass(frozen=True)
class TimeOffsetInfo:
    """What ``estimate_time_offset`` found, besides the offset.

    Fields:
        offset_correlation_s: the coarse offset: the peak of the normalised cross-correlation
            of the two angular-speed signals, refined by a parabola through its 3 top lags.
        correlation: the correlation coefficient at that peak (1 = identical speed profiles).
        lags_s, correlations: (L,) every lag tried (s, ``t_b + lag`` against ``t_a``) and its
            correlation coefficient (NaN where the overlap was too short).
        residual_rms_rad: RMS over the inlier pairs of (rotation angle of stream a's relative
            motion) - (stream b's), at the refined offset; this is what the refinement
            minimises (rad).
        n_pairs, n_inliers: relative-motion pairs used, and kept after the 4-sigma (MAD) cut.
        grid_step_s, window_s: the common grid's step and the relative-motion interval.
        interpolated: which stream was SLERP-interpolated in the refinement (``"a"`` or
            ``"b"``: the denser one; the other's samples are used as they are).
    """

    offset_correlation_s: float
    correlation: float
    lags_s: np.ndarray
    correlations: np.ndarray
    residual_rms_rad: float
    n_pairs: int
    n_inliers: int
    grid_step_s: float
    window_s: float
    interpolated: str
    applies_to: str = "t_b + offset_s aligns with t_a"


def _speed_on_grid(t, q, grid, window_s, max_gap_s):
    """Angular speed (rad/s) between grid[i] and grid[i] + window_s, NaN where unknown."""
    qa, _, _, ina = _slerp_q(grid, t, q)
    qb, _, _, inb = _slerp_q(grid + window_s, t, q)
    speed = _angle_between(qa, qb) / window_s
    # no speed across a gap in the samples
    gaps = np.diff(t) > max_gap_s
    if gaps.any():
        cum = np.concatenate([[0], np.cumsum(gaps)])
        ka = np.clip(np.searchsorted(t, grid, side="right") - 1, 0, len(t) - 1)
        kb = np.clip(np.searchsorted(t, grid + window_s, side="left"), 0, len(t) - 1)
        speed[cum[kb] != cum[ka]] = np.nan
    speed[~(ina & inb)] = np.nan
    return speed


def _correlate(s_a, s_b, max_lag, min_overlap):
    """Pearson correlation of s_a[i + j] with s_b[i] (NaN = missing) for j in -max_lag..max_lag.

    Every sum over the overlapping, valid pairs is one FFT cross-correlation.
    """
    n = len(s_a)
    ma, mb = np.isfinite(s_a).astype(np.float64), np.isfinite(s_b).astype(np.float64)
    a, b = np.where(ma > 0, s_a, 0.0), np.where(mb > 0, s_b, 0.0)
    size = 1 << int(math.ceil(math.log2(2 * n)))
    lags = np.arange(-max_lag, max_lag + 1)

    def xcorr(x, y):  # sum_i x[i + j] y[i] at the lags
        c = np.fft.irfft(np.fft.rfft(x, size) * np.conj(np.fft.rfft(y, size)), size)
        return c[lags % size]

    count = np.rint(xcorr(ma, mb))
    sa, sb = xcorr(a, mb), xcorr(ma, b)
    sab, saa, sbb = xcorr(a, b), xcorr(a * a, mb), xcorr(ma, b * b)
    with np.errstate(invalid="ignore", divide="ignore"):
        cov = sab - sa * sb / count
        var = (saa - sa**2 / count) * (sbb - sb**2 / count)
        r = cov / np.sqrt(var)
    r[(count < min_overlap) | ~(var > 0)] = np.nan
    return lags, r


def _golden_min(f, lo, hi, tol):
    """Minimum of a unimodal f on [lo, hi] by golden-section search, to ``tol``."""
    x1, x2 = hi - _GOLDEN * (hi - lo), lo + _GOLDEN * (hi - lo)
    f1, f2 = f(x1), f(x2)
    while hi - lo > tol:
        if f1 <= f2:
            hi, x2, f2 = x2, x1, f1
            x1 = hi - _GOLDEN * (hi - lo)
            f1 = f(x1)
        else:
            lo, x1, f1 = x1, x2, f2
            x2 = lo + _GOLDEN * (hi - lo)
            f2 = f(x2)
    return 0.5 * (lo + hi)


def estimate_time_offset(
    t_a: npt.ArrayLike,
    T_a: npt.ArrayLike,
    t_b: npt.ArrayLike,
    T_b: npt.ArrayLike,
    *,
    max_offset_s: float | int = 1.0,
    window_s: float | int = 0.5,
    grid_step_s: float | int | None = None,
    tol_s: float | int = 1e-5,
) -> tuple[float, TimeOffsetInfo]:
    """Time offset between two pose streams of one rigidly linked pair (hand and eye).

    t_a (N,), T_a (N, 4, 4): stream a, e.g. ``T_base_hand`` (s, m); t_b (M,), T_b (M, 4, 4):
    stream b, e.g. ``T_cam_target`` (or ``T_target_cam``: only rotation angles are used, which
    inverting a stream or changing its fixed frames does not change). Times must be strictly
    increasing and on one clock up to the unknown offset.

    Returns ``(offset_s, info)``: **``t_b + offset_s`` aligns with t_a**: stream b's pose
    stamped ``t_b[k]`` happened when stream a's clock read ``t_b[k] + offset_s`` (so to put b
    on a's clock, add offset_s to t_b). ``info``: a ``TimeOffsetInfo``.

    Method:
        1. coarse: both streams' rotations are SLERP-resampled on one grid (``grid_step_s``,
           default a quarter of the smaller median sample interval), their angular speed
           ``angle(R(t)^T R(t + window_s)) / window_s`` computed on it, and the normalised
           cross-correlation of the two speed signals maximised over lags in
           ``[-max_offset_s, max_offset_s]`` (parabolic peak through the top 3 lags);
        2. refine: golden-section search, within 4 grid steps of the coarse offset, of the
           hand-eye consistency residual: for pairs of samples of the sparser stream
           ``window_s`` apart, the rotation angle of its relative motion against that of the
           denser stream SLERP-interpolated at the same (shifted) times (``A X = X B`` makes
           the two angles equal for any hand-eye X); pairs off by more than 4 sigma (MAD) at
           the coarse offset are left out.
    It needs rotation that changes speed (a stream at constant angular speed, or not turning,
    has no time structure to match).

    Raises InputError for malformed streams, too little overlap or rotation, or a
    correlation peak at the edge of the lag range (raise ``max_offset_s``).
    """
    t_a, T_a = _check_stream(t_a, T_a, "stream a")
    t_b, T_b = _check_stream(t_b, T_b, "stream b")
    for name, v in (("max_offset_s", max_offset_s), ("window_s", window_s), ("tol_s", tol_s)):
        if not (isinstance(v, int | float) and math.isfinite(v) and v > 0):
            raise InputError(f"{name} must be a positive number of seconds, got {v!r}")
    dt_a, dt_b = float(np.median(np.diff(t_a))), float(np.median(np.diff(t_b)))
    step = grid_step_s if grid_step_s is not None else min(dt_a, dt_b) / 4
    if not (isinstance(step, int | float) and math.isfinite(step) and step > 0):
        raise InputError(f"grid_step_s must be a positive number of seconds, got {step!r}")
    if window_s < 2 * max(dt_a, dt_b):
        raise InputError(
            f"window_s ({window_s} s) must span at least 2 samples of the slower stream"
            f" ({2 * max(dt_a, dt_b):.4g} s); raise window_s"
        )
    overlap = min(t_a[-1], t_b[-1] + max_offset_s) - max(t_a[0], t_b[0] - max_offset_s)
    if overlap < 10 * window_s:
        raise InputError(
            f"the streams overlap by {max(overlap, 0):.3g} s (allowing +-{max_offset_s} s), less"
            f" than 10 windows of {window_s} s; record them over the same time"
        )
    q_a = _continuous(_q_xyzw_from_R(T_a[:, :3, :3]))
    q_b = _continuous(_q_xyzw_from_R(T_b[:, :3, :3]))

    # 1. coarse: cross-correlate angular speeds on one grid
    t0 = min(t_a[0], t_b[0]) - max_offset_s
    n = int(math.ceil((max(t_a[-1], t_b[-1]) + max_offset_s - t0) / step)) + 1
    grid = t0 + step * np.arange(n)
    gap_a, gap_b = 5 * dt_a, 5 * dt_b
    s_a = _speed_on_grid(t_a, q_a, grid, window_s, gap_a)
    s_b = _speed_on_grid(t_b, q_b, grid, window_s, gap_b)
    for name, s in (("stream a", s_a), ("stream b", s_b)):
        fin = s[np.isfinite(s)]
        if fin.size < 10 or np.std(fin) < 1e-3:
            raise InputError(
                f"{name} barely changes its angular speed (std {np.std(fin) if fin.size else 0:.3g}"
                " rad/s): the time offset is unobservable; record a motion that turns and stops"
            )
    max_lag = int(math.ceil(max_offset_s / step))
    min_overlap = int(5 * window_s / step)
    lags, r = _correlate(s_a, s_b, max_lag, min_overlap)
    if not np.isfinite(r).any():
        raise InputError("the streams do not overlap at any lag within max_offset_s")
    j = int(np.nanargmax(r))
    if j == 0 or j == len(lags) - 1 or not np.isfinite(r[j - 1]) or not np.isfinite(r[j + 1]):
        raise InputError(
            f"the best time offset is at the edge of the range searched (+-{max_offset_s} s):"
            " raise max_offset_s (or check that the streams are of one rigid pair)"
        )
    den = r[j - 1] - 2 * r[j] + r[j + 1]
    frac = 0.5 * (r[j - 1] - r[j + 1]) / den if den < 0 else 0.0
    coarse = float((lags[j] + frac) * step)

    # 2. refine: relative-rotation angles of the sparse stream's own sample pairs against the
    # dense stream interpolated at the same times (shifted to its clock)
    if dt_a <= dt_b:  # a dense: b's samples; a at t_b + d
        interp, t_s, q_s, t_d, q_d, sign = "a", t_b, q_b, t_a, q_a, 1.0
    else:  # b dense: a's samples; b at t_a - d
        interp, t_s, q_s, t_d, q_d, sign = "b", t_a, q_a, t_b, q_b, -1.0
    m = max(1, round(window_s / float(np.median(np.diff(t_s)))))
    i1 = np.arange(len(t_s) - m)
    i2 = i1 + m
    span = t_s[i2] - t_s[i1]
    reach = 4 * step  # the refinement looks within this of the coarse offset
    lo, hi = coarse - reach, coarse + reach
    shifts = sign * np.array([lo, hi])
    ok = span <= 2 * window_s
    for sh in shifts:
        ok &= (t_s[i1] + sh >= t_d[0]) & (t_s[i2] + sh <= t_d[-1])
    i1, i2 = i1[ok], i2[ok]
    if len(i1) < 10:
        raise InputError("too few pose pairs overlap for the refinement; record longer streams")
    theta_s = _angle_between(q_s[i1], q_s[i2])

    def residuals(d):
        qa = _slerp_q(t_s[i1] + sign * d, t_d, q_d)[0]
        qb = _slerp_q(t_s[i2] + sign * d, t_d, q_d)[0]
        return _angle_between(qa, qb) - theta_s

    e0 = residuals(coarse)
    sigma = 1.4826 * np.median(np.abs(e0 - np.median(e0)))
    inl = np.abs(e0 - np.median(e0)) <= 4 * max(sigma, 1e-12)
    theta_s = theta_s[inl]
    i1, i2 = i1[inl], i2[inl]

    def cost(d):
        e = residuals(d)
        return float(e @ e)

    # a scan first (every quarter grid step), so the golden section starts in the right valley
    ds = np.linspace(lo, hi, 33)
    costs = np.array([cost(d) for d in ds])
    k = int(np.argmin(costs))
    if k in (0, len(ds) - 1):
        raise InputError(
            f"the refined time offset runs to the edge of +-{reach:.3g} s around the"
            f" correlation's {coarse:.6g} s: the streams disagree; check that they are of one"
            " rigid pair and on one clock (or pass a smaller grid_step_s)"
        )
    offset = _golden_min(cost, ds[k - 1], ds[k + 1], tol_s)
    e = residuals(offset)
    info = TimeOffsetInfo(
        offset_correlation_s=coarse,
        correlation=float(r[j]),
        lags_s=lags * step,
        correlations=r,
        residual_rms_rad=float(np.sqrt(np.mean(e**2))),
        n_pairs=int(len(inl)),
        n_inliers=int(inl.sum()),
        grid_step_s=float(step),
        window_s=float(window_s),
        interpolated=interp,
    )
    return float(offset), info
