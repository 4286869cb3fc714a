"""Paper 002's two arms: two 6-axis arms (``arm6``) on either side of the bin, their reach,
and a scheduler that shares the picks between them.

Frames (``docs/conventions.md``): the cell's ``base`` frame (z up; the bin floor centre at
``BIN_ORIGIN_BASE``, the fixed pair's ``T_base_cam0``) holds every pick point; each arm's own
base frame is ``T_base_arm`` in it. Metres and seconds; host-side numpy (float64).

Assumed figures (the paper gives none; they set the schedule, not the vision):
    reach: a sphere of ``reach_m`` = 0.47 m about the arm's base origin, less an inner
        ``min_reach_m`` = 0.10 m (a small 6-axis arm of the 0.4-0.6 m class), bases 0.42 m
        either side of the bin centre (base y = +-0.42 m, on the table): each arm reaches its
        own half of ``bin_000`` and a strip of about +-30-50 mm about the centre line; no
        arm reaches the far side.
    cycle: per pick ``fixed_s`` = 2.0 s (descend, suction, lift, place at a chute beside the
        arm, return: the moves that do not depend on where the object lies) plus the travel
        ``2 |p - p_home| / speed_m_s`` from the arm's waiting pose ``p_home`` (0.25 m above the
        bin floor, over the bin's edge on its side) to the pick and back, at 0.5 m/s.
"""

import dataclasses

import numpy as np

from ..errors import InputError
from ._rigs import BIN_ORIGIN_BASE

ARM_OFFSET_M = 0.42
ARM_REACH_M = 0.47
ARM_MIN_REACH_M = 0.10
ARM_FIXED_S = 2.0
ARM_SPEED_M_S = 0.5


@dataclasses.dataclass(frozen=True)
class Arm:
    """One arm of the cell.

    Fields:
        name: ``"left"`` / ``"right"`` (or any label).
        T_base_arm: (4, 4) float64, the arm's base frame in the cell's base frame (m).
        reach_m: outer reach radius about the arm's base origin (m).
        min_reach_m: inner radius it cannot reach (m).
        p_home_base: (3,) float64, the waiting pose's tool point in the base frame (m).
        fixed_s: the part of a pick's cycle that does not depend on the pick point (s).
        speed_m_s: mean tool speed between ``p_home_base`` and the pick (m/s; inf: no
            travel time).
        robot: the robot model (``"arm6"``, binjax.synth.ROBOTS).
    """

    name: str
    T_base_arm: np.ndarray
    reach_m: float = ARM_REACH_M
    min_reach_m: float = ARM_MIN_REACH_M
    p_home_base: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(3))
    fixed_s: float = ARM_FIXED_S
    speed_m_s: float = ARM_SPEED_M_S
    robot: str = "arm6"

    @property
    def p_base(self) -> np.ndarray:
        """(3,) the arm's base origin in the cell's base frame (m)."""
        return np.asarray(self.T_base_arm, dtype=np.float64)[:3, 3]

    def reaches(self, p_base) -> np.ndarray:
        """(...,) bool: the points ``p_base`` (..., 3) m lie within the arm's reach."""
        r = np.linalg.norm(np.asarray(p_base, dtype=np.float64) - self.p_base, axis=-1)
        return (r <= self.reach_m) & (r >= self.min_reach_m)

    def cycle_s(self, p_base) -> np.ndarray:
        """(...,) the cycle time of picking at ``p_base`` (..., 3) m (s): ``fixed_s + 2 |p -
        p_home| / speed_m_s``."""
        d = np.linalg.norm(np.asarray(p_base, dtype=np.float64) - self.p_home_base, axis=-1)
        return self.fixed_s + 2.0 * d / self.speed_m_s


def dual_arms(
    *,
    offset_m: float = ARM_OFFSET_M,
    reach_m: float = ARM_REACH_M,
    fixed_s: float = ARM_FIXED_S,
    speed_m_s: float = ARM_SPEED_M_S,
) -> tuple[Arm, Arm]:
    """The two arms of 002's cell: ``left`` at base y = +offset_m, ``right`` at -offset_m,
    level with the bin centre (``BIN_ORIGIN_BASE``), each facing the bin (its x towards it).

    Args:
        offset_m: distance of each arm's base from the bin centre along base y (m).
        reach_m: each arm's reach radius (m).
        fixed_s, speed_m_s: each arm's cycle-time model (see ``Arm``; s, m/s).

    Returns:
        (left, right) Arms; their waiting poses 0.25 m above the bin floor over the bin's long
        edges (base y = +-0.10 m).
    """
    arms = []
    for name, side in (("left", 1.0), ("right", -1.0)):
        T = np.eye(4)
        c, s = 0.0, -side  # yaw -90 / +90 deg: the arm's x points at the bin
        T[:3, :3] = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        T[:3, 3] = BIN_ORIGIN_BASE + [0.0, side * offset_m, 0.0]
        home = BIN_ORIGIN_BASE + [0.0, side * 0.10, 0.25]
        arms.append(Arm(name, T, reach_m=reach_m, p_home_base=home, fixed_s=fixed_s,
                        speed_m_s=speed_m_s))  # fmt: skip
    return arms[0], arms[1]


@dataclasses.dataclass(frozen=True)
class PickSchedule:
    """Which arm takes each pick, and when.

    Fields (n picks, m arms; times in s from 0, the time ``busy_until_s`` counts from):
        arm: (n,) int, the arm index of each pick, -1 if no arm reaches it (skipped).
        start_s, end_s: (n,) float64 each pick's start and end (NaN where skipped).
        share: (m,) float64, each arm's fraction of the picks taken (sums to 1, or 0s).
        makespan_s: the time the last pick ends (0 if none is taken).
        cycle_s: the mean time per pick taken, ``makespan_s / picks taken`` (inf if none).
    """

    arm: np.ndarray
    start_s: np.ndarray
    end_s: np.ndarray
    share: np.ndarray
    makespan_s: float
    cycle_s: float


def schedule_picks(
    p_base, *, arms=None, busy_until_s=None, dispatch_s: float = 0.0
) -> PickSchedule:
    """Share a sequence of picks between the arms (greedy, in order).

    Picks are dispatched in the order given (pick i never starts before pick i - 1: each
    pick is chosen from the pile as the earlier ones left it) and at least ``dispatch_s``
    after the previous dispatch (the vision's time per image). At pick i's dispatch time t,
    among the arms that reach it (``Arm.reaches``): the nearest (smallest distance from its
    base to the pick) of those free at t (``busy_until <= t``); if none is free, the one that
    frees first (ties: the lower index), the pick then starting when it frees. The arm is
    busy for ``Arm.cycle_s(p)``. A pick no arm reaches is skipped (arm -1).

    Args:
        p_base: (n, 3) pick points in the cell's base frame (m), in pick order.
        arms: the Arms (default ``dual_arms()``).
        busy_until_s: (m,) the time each arm is busy until at the start (s; default 0s).
        dispatch_s: the least time between successive dispatches (s, >= 0).

    Returns:
        PickSchedule.
    """
    arms = tuple(dual_arms() if arms is None else arms)
    p = np.asarray(p_base, dtype=np.float64).reshape(-1, 3)
    busy = np.zeros(len(arms)) if busy_until_s is None else np.array(busy_until_s, dtype=float)
    if busy.shape != (len(arms),) or not np.all(np.isfinite(busy)) or dispatch_s < 0:
        raise InputError(
            f"busy_until_s needs one finite time (s) per arm ({len(arms)}) and dispatch_s >= 0;"
            f" got {busy_until_s!r}, {dispatch_s!r}"
        )
    n = len(p)
    arm = np.full(n, -1)
    start, end = np.full(n, np.nan), np.full(n, np.nan)
    t = 0.0
    for i in range(n):
        can = [a for a, A in enumerate(arms) if A.reaches(p[i])]
        if not can:
            continue
        free = [a for a in can if busy[a] <= t]
        if free:
            a = min(free, key=lambda a: (np.linalg.norm(p[i] - arms[a].p_base), a))
            t0 = t
        else:
            a = min(can, key=lambda a: (busy[a], a))
            t0 = float(busy[a])
        arm[i], start[i] = a, t0
        end[i] = busy[a] = t0 + float(arms[a].cycle_s(p[i]))
        t = t0 + dispatch_s
    taken = arm >= 0
    k = int(taken.sum())
    share = np.array([np.sum(arm == a) for a in range(len(arms))], float) / max(k, 1)
    makespan = float(np.max(end[taken])) if k else 0.0
    return PickSchedule(arm, start, end, share, makespan, makespan / k if k else float("inf"))
