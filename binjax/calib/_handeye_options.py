"""``HandeyeOptions``: how ``calibrate_handeye`` weighs, rejects and solves."""

import dataclasses


@dataclasses.dataclass(frozen=True, kw_only=True)
class HandeyeOptions:
    """The tuning knobs of ``calibrate_handeye`` (immutable; the data stay its arguments).

    Derive a variant with ``dataclasses.replace``::

        opts = dataclasses.replace(HandeyeOptions(), pose_sigma=(0.02, 0.2), loss="cauchy")
        res = calibrate_handeye(q, seen, p_target, T_base_flange, ..., options=opts)

    The values are checked when ``calibrate_handeye`` runs (an ``InputError`` there).

    Attributes:
        measurement_sigma_m: the standard deviation (m) of the extra measurements,
            ``target_height_m`` and ``touch_off``. Default 1e-4 (0.1 mm).
        pose_sigma: ``(deg, mm)``: the robot's pose error (1 sigma) of the rotation about,
            and the translation along, each base-frame axis: two numbers, or two 3-vectors
            (x, y, z; e.g. ``((0, 0, 0.02), 0.2)`` for a SCARA, whose poses only err about
            z). With it the robot poses are uncertain too (errors-in-variables, marginalised
            per view). Default None: the robot poses are taken as exact.
        loss: the robust loss on each point's |error|: ``"huber"`` (default), ``"cauchy"``
            or ``"linear"`` (plain least squares).
        loss_scale_px: the robust loss's scale (px of |error|). Default None: 3 sigma, with
            sigma the per-coordinate residual sigma of the previous round.
        outlier_sigma: a point with |error| > ``outlier_sigma`` sigma is dropped (it may come
            back in a later round); ``inf`` disables the rule. Default 5.
        max_rounds: the most (solve, re-weight) rounds. Default 5.
        leave_one_out: compute the leave-one-view-out errors (one warm-started refit per
            view). Default True.
        rank_rtol: the relative singular value of the column-scaled Jacobian below which a
            direction is unobservable. Default 1e-6.
        max_steps: the most Levenberg-Marquardt steps per solve. Default 200.
    """

    measurement_sigma_m: float = 1e-4
    pose_sigma: tuple | None = None
    loss: str = "huber"
    loss_scale_px: float | None = None
    outlier_sigma: float = 5.0
    max_rounds: int = 5
    leave_one_out: bool = True
    rank_rtol: float = 1e-6
    max_steps: int = 200
