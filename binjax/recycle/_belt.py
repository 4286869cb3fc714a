"""Belt motion: where an object will be when the robot gets there (JAX, float64).

The paper's objects move on a conveyor while the vision computer works (80 ms per sub-frame,
its conclusions) and while the SCARA arm travels; the position from stereo is the object's
position at the frame's capture time. binjax's model: the belt moves rigidly at a constant
velocity ``v`` (m/s, robot base frame), so ``p(t) = p(t_capture) + (t - t_capture) v``. A pick
plan starts the arm when the vision result is ready, ``t_ready = t_capture + latency_s``, from
the tool's position at that time; the arm covers distance at ``robot_speed_m_s`` plus a fixed
``settle_s`` (acceleration, descent, vacuum), and meets the object where it will be.
Times in s, points in m, in the robot base frame.
"""

import equinox as eqx
import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Bool, Float


def predict_on_belt(
    p_base: Float[ArrayLike, " 3"],
    t_capture: Float[ArrayLike, ""],
    t_pick: Float[ArrayLike, ""],
    belt_velocity_m_s: Float[ArrayLike, " 3"],
) -> Float[Array, " 3"]:
    """The object's position at ``t_pick``: ``p_base + (t_pick - t_capture) v``.

    Args:
        p_base: (3,) position at the capture time (m, base frame).
        t_capture, t_pick: () times (s), on one clock.
        belt_velocity_m_s: (3,) belt velocity (m/s, base frame).

    Returns:
        (3,) float64 (m, base frame). jit / vmap.
    """
    p = jnp.asarray(p_base, dtype=jnp.float64)
    v = jnp.asarray(belt_velocity_m_s, dtype=jnp.float64)
    dt = jnp.asarray(t_pick, dtype=jnp.float64) - jnp.asarray(t_capture, dtype=jnp.float64)
    return p + dt * v


class PickPlan(eqx.Module):
    """When and where to pick one object on the moving belt (``plan_pick``).

    Fields:
        t_pick: () float64 s, when the gripper meets the object.
        p_pick_base: (3,) float64 m, the object's position then (base frame).
        travel_s: () float64 s, the arm's travel time ``|p_pick - p_tool| / robot_speed``.
        ok: () bool; False where the arm is not faster than the belt (no interception), and
            then ``t_pick = t_ready + settle_s`` and ``p_pick_base`` is the object there.
    """

    t_pick: Float[Array, ""]
    p_pick_base: Float[Array, " 3"]
    travel_s: Float[Array, ""]
    ok: Bool[Array, ""]


def plan_pick(
    p_base: Float[ArrayLike, " 3"],
    t_capture: Float[ArrayLike, ""],
    belt_velocity_m_s: Float[ArrayLike, " 3"],
    p_tool_base: Float[ArrayLike, " 3"],
    *,
    latency_s: Float[ArrayLike, ""],
    robot_speed_m_s: Float[ArrayLike, ""],
    settle_s: Float[ArrayLike, ""] = 0.0,
) -> PickPlan:
    """Latency-aware pick time: the earliest meeting of the arm and the moving object.

    SYNOPSIS
        plan = plan_pick(p_base, t_frame, v_belt, p_tool, latency_s=0.08, robot_speed_m_s=1.0)

    The arm leaves ``p_tool_base`` at ``t_ready = t_capture + latency_s`` and arrives after
    ``settle_s + |p - p_tool| / robot_speed_m_s``; the pick time solves
    ``|p(t_pick) - p_tool| = robot_speed (t_pick - t_ready - settle_s)`` with ``p(t)`` from
    ``predict_on_belt``, a quadratic in ``tau = t_pick - t_ready - settle_s``:
    ``(s^2 - |v|^2) tau^2 - 2 (d . v) tau - |d|^2 = 0``, ``d = p(t_ready + settle_s) -
    p_tool``, whose root ``tau >= 0`` exists when ``s > |v|``.

    Args:
        p_base: (3,) object position at ``t_capture`` (m, base frame).
        t_capture: () capture time of the frame (s).
        belt_velocity_m_s: (3,) belt velocity (m/s, base frame).
        p_tool_base: (3,) tool position when the arm starts (m, base frame).
        latency_s: vision + communication time from capture to the command (s).
        robot_speed_m_s: the arm's mean Cartesian speed (m/s), > 0.
        settle_s: fixed time added to every move (s).

    Returns:
        ``PickPlan``. jit / vmap.
    """
    v = jnp.asarray(belt_velocity_m_s, dtype=jnp.float64)
    tool = jnp.asarray(p_tool_base, dtype=jnp.float64)
    t_ready = jnp.asarray(t_capture, dtype=jnp.float64) + latency_s
    d = predict_on_belt(p_base, t_capture, t_ready + settle_s, v) - tool
    a = jnp.asarray(robot_speed_m_s, dtype=jnp.float64) ** 2 - v @ v
    bq = d @ v
    c = d @ d
    ok = a > 0
    a_safe = jnp.where(ok, a, 1.0)
    tau = jnp.where(ok, (bq + jnp.sqrt(jnp.maximum(bq * bq + a_safe * c, 0.0))) / a_safe, 0.0)
    t_pick = t_ready + settle_s + tau
    return PickPlan(
        t_pick=t_pick,
        p_pick_base=predict_on_belt(p_base, t_capture, t_pick, v),
        travel_s=tau,
        ok=ok,
    )
