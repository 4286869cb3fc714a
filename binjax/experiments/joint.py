"""Sequential vs joint: a stereo rig and its hand-eye fitted in turn or in one objective.

On synthetic data with known truth (``binjax.joint.synthetic_joint``: projections of the
true chain with pixel, robot-pose and touch-off noise; not rendered images), two set-ups:
  - arm eye-in-hand: the 80 mm pair on a 6-DOF arm's flange, a chessboard on the table;
  - SCARA eye-to-hand: the fixed pair, a chessboard on the SCARA's flange (fronto-parallel
    only, so the pair's intrinsics come from 10 bench views off the robot), whose hand-eye
    z is unobservable from its motion.
For each of ``seeds`` draws: the sequential chain (``fit_sequential``: calibrate, then the
hand-eye with the intrinsics frozen; the SCARA's height typed with ``height_sigma_mm``
error, as ``binjax handeye --target-height``) and the joint fit (``fit_joint``: one
objective, the robot's touch-offs of object points in it), on the same data. Reported: the
intrinsics', baseline's and hand-eye's errors, the pick-point error in the base frame (from
the calibration alone: exact pixels; and with the pick's own pixel noise), pick success
(error within ``tolerance_mm``), and whether the joint's pick sigmas are honest
(std of error / sigma per axis). The SCARA's touch-off curve: the joint fit with 0, 1, 2, ...
touch-offs (0 is refused: the z is unobservable).
"""

import dataclasses

import jax
import matplotlib
import numpy as np
from tqdm import tqdm

from ..errors import InputError
from ..joint import fit_joint, fit_sequential, synthetic_joint
from ._report import ExperimentResult, metric, table_md
from ._stats import wilson
from .handeye import hand_eye_error

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

NAME = "joint"
CASES = {"arm": ("arm", "eye-in-hand"), "scara": ("scara", "eye-to-hand")}
LENSMODEL = "opencv5"
# Claims (module CLAIMS): joint no worse than sequential on every parameter's mean error
# (no tolerance), strictly better on the pick-point error (the paired difference's 95 %
# interval above 0, over >= 20 seeds), and std(error / sigma) of the joint picks in
# 0.67-1.5; the SCARA z resolved by touch-offs alone.
SIGMA_RATIO = (0.67, 1.5)
CLAIMS = ("joint_no_worse", "pick_error_better", "sigma_honest", "scara_touch_offs")


@dataclasses.dataclass(frozen=True)
class Config:
    """Settings (units in the names)."""

    seeds: int = 20
    n_views: int = 20
    n_touch: int = 12
    n_bins: int = 3
    n_picks: int = 60
    noise_px: float = 0.3
    touch_noise_px: float = 0.2
    touch_sigma_mm: float = 0.2
    pose_noise_deg: float = 0.02
    pose_noise_mm: float = 0.2
    height_sigma_mm: float = 0.5
    tolerance_mm: float = 2.0
    touch_counts: tuple = (0, 1, 2, 4, 8, 16)
    touch_seeds: int = 5
    cases: tuple = ("arm", "scara")


QUICK = Config(seeds=3, n_views=12, n_picks=40, touch_counts=(0, 1, 4), touch_seeds=1)
# the notebook's test run: one arm seed at QUICK's shapes (its compiled fits are reused from
# the compilation cache), no touch-off curve
SMOKE = Config(seeds=1, n_views=12, n_picks=20, touch_counts=(), cases=("arm",))


def _draw(key, cfg: Config, case: str, n_touch: int | None = None):
    robot, mode = CASES[case]
    return synthetic_joint(
        key, robot=robot, mode=mode, n_views=cfg.n_views, n_bins=cfg.n_bins,
        n_touch=cfg.n_touch if n_touch is None else n_touch, n_picks=cfg.n_picks,
        noise_px=cfg.noise_px, touch_noise_px=cfg.touch_noise_px,
        touch_sigma_m=1e-3 * cfg.touch_sigma_mm, pose_noise_deg=cfg.pose_noise_deg,
        pose_noise_mm=cfg.pose_noise_mm,
    )  # fmt: skip


def _typed_height(key, truth, cfg: Config, case: str) -> float | None:
    if case != "scara":
        return None
    err = 1e-3 * cfg.height_sigma_mm * float(jax.random.normal(jax.random.fold_in(key, 7)))
    return float(truth.T_anchor_target[2, 3]) + err


def errors(chain, truth, picks, cfg: Config) -> dict:
    """One estimate's errors against the truth (mm, deg, px) and its picks."""
    e_he = hand_eye_error(chain.T_hand_eye, truth.T_hand_eye)
    e_cal, e_all, z, sig = [], [], [], []
    for i in range(len(picks.bin)):
        p, cov = chain.pick(picks.u0[i], picks.u1[i], picks.bin[i])
        p_exact, _ = chain.pick(picks.u0_true[i], picks.u1_true[i], picks.bin[i])
        e_all.append(p - picks.p_base[i])
        e_cal.append(p_exact - picks.p_base[i])
        if cov is not None:
            s = np.sqrt(np.diag(cov))
            z.append((p - picks.p_base[i]) / s)
            sig.append(np.linalg.norm(s))
    e_cal = 1e3 * np.linalg.norm(e_cal, axis=1)
    e_all = 1e3 * np.linalg.norm(e_all, axis=1)
    f_err = np.abs(chain.intrinsics[:, :2] - truth.intrinsics[:, :2]).mean()
    c_err = np.abs(chain.intrinsics[:, 2:4] - truth.intrinsics[:, 2:4]).mean()
    b = np.linalg.norm(chain.rt_cam_cam0[0, 3:]) - np.linalg.norm(truth.rt_cam_cam0[0, 3:])
    return {
        "focal_error_px": float(f_err),
        "centre_error_px": float(c_err),
        "baseline_error_mm": float(1e3 * abs(b)),
        "handeye_rotation_error_deg": float(np.degrees(np.linalg.norm(e_he[:3]))),
        "handeye_translation_error_mm": float(1e3 * np.linalg.norm(e_he[3:])),
        "pick_error_mm": float(e_cal.mean()),
        "pick_error_with_pixel_noise_mm": float(e_all.mean()),
        "picks_ok": int((e_all <= cfg.tolerance_mm).sum()),
        "picks": len(e_all),
        "zscores": np.array(z) if z else None,
        "pick_sigma_mm": 1e3 * np.array(sig) if sig else None,
    }


PARAMETERS = (
    "focal_error_px",
    "centre_error_px",
    "baseline_error_mm",
    "handeye_rotation_error_deg",
    "handeye_translation_error_mm",
    "pick_error_mm",
)


def compare(key, cfg: Config, case: str, *, progress: bool = True) -> dict:
    """Sequential vs joint over ``cfg.seeds`` draws of one case: per-seed errors and their
    summary (means, the paired pick-error difference's 95 % interval, sigma ratio)."""
    rows = {"sequential": [], "joint": []}
    keys = jax.random.split(key, cfg.seeds)
    for k in tqdm(keys, desc=f"joint fit: {case}", disable=not progress):
        data, truth, picks = _draw(k, cfg, case)
        _, mode = CASES[case]
        seq = fit_sequential(data, mode=mode, lensmodel=LENSMODEL,
                             target_height_m=_typed_height(k, truth, cfg, case))  # fmt: skip
        joint = fit_joint(data, mode=mode, lensmodel=LENSMODEL, seed=seq)
        rows["sequential"].append(errors(seq, truth, picks, cfg))
        rows["joint"].append(errors(joint, truth, picks, cfg))
    out = {"seeds": cfg.seeds}
    for method, rs in rows.items():
        out[method] = {p: float(np.mean([r[p] for r in rs])) for p in PARAMETERS}
        out[method]["pick_error_with_pixel_noise_mm"] = float(
            np.mean([r["pick_error_with_pixel_noise_mm"] for r in rs])
        )
        ok, n = sum(r["picks_ok"] for r in rs), sum(r["picks"] for r in rs)
        out[method]["pick_success_rate"] = ok / n
        out[method]["pick_success_interval"] = wilson(ok, n)
    diff = np.array([s["pick_error_mm"] - j["pick_error_mm"]
                     for s, j in zip(rows["sequential"], rows["joint"], strict=True)])  # fmt: skip
    half = 1.96 * diff.std(ddof=1) / np.sqrt(len(diff)) if len(diff) > 1 else np.inf
    out["pick_error_difference_mm"] = float(diff.mean())
    mean = float(diff.mean())
    out["pick_error_difference_interval_mm"] = (mean - float(half), mean + float(half))
    z = np.concatenate([r["zscores"] for r in rows["joint"]])
    out["sigma_ratio_joint"] = float(z.std())
    out["sigma_ratio_per_axis"] = z.std(axis=0).tolist()
    out["per_seed"] = {
        m: [{k: v for k, v in r.items() if k not in ("zscores", "pick_sigma_mm")} for r in rs]
        for m, rs in rows.items()
    }
    out["no_worse"] = {p: out["joint"][p] <= out["sequential"][p] for p in PARAMETERS}
    out["_map"] = (picks.p_base, rows["joint"][-1]["pick_sigma_mm"])  # the last seed's
    return out


def touch_curve(key, cfg: Config, *, progress: bool = True) -> list[dict]:
    """The SCARA's joint fit with each count of touch-offs: refused at 0; else the hand-eye
    translation error along z and overall (mean over ``touch_seeds`` draws, mm)."""
    out = []
    keys = jax.random.split(key, cfg.touch_seeds)
    n_max = max(cfg.n_touch, *cfg.touch_counts)  # compare's shapes: its compiled fits reused
    draws = [_draw(k, cfg, "scara", n_touch=n_max) for k in keys]
    # the sequential seed ignores the touch-offs: one per draw, its unresolved height at 0
    # as fit_joint seeds it itself (0 touch-offs go through fit_joint's own refusal)
    seeds = {}
    for n in tqdm(cfg.touch_counts, desc="SCARA touch-offs", disable=not progress):
        ez, et, refused = [], [], None
        for i, (data, truth, _) in enumerate(draws):
            if n and i not in seeds:
                seeds[i] = fit_sequential(data, mode="eye-to-hand", lensmodel=LENSMODEL,
                                          target_height_m=0.0)  # fmt: skip
            # the first n touch-offs located (the rest unseen: one shape, one compiled fit)
            seen = np.asarray(data.touch_seen).copy()
            seen[:, n:] = 0.0
            data = dataclasses.replace(data, touch_seen=seen)
            try:
                fit = fit_joint(data, mode="eye-to-hand", lensmodel=LENSMODEL,
                                seed=seeds[i] if n else None)  # fmt: skip
            except InputError as err:
                refused = str(err)
                break
            d = fit.T_hand_eye[:3, 3] - truth.T_hand_eye[:3, 3]
            ez.append(1e3 * abs(d[2]))
            et.append(1e3 * np.linalg.norm(d))
        out.append({
            "touch_offs": n, "refused": refused,
            "z_error_mm": None if refused else float(np.mean(ez)),
            "translation_error_mm": None if refused else float(np.mean(et)),
        })  # fmt: skip
    return out


def figure(results: dict, curve: list[dict]):
    """Per-seed pick error (sequential vs joint), the joint's pick sigma over the bin, and
    the SCARA's hand-eye error against its number of touch-offs."""
    fig, ax = plt.subplots(1, 3, figsize=(15, 4.2))
    for i, (case, res) in enumerate(results.items()):
        s = [r["pick_error_mm"] for r in res["per_seed"]["sequential"]]
        j = [r["pick_error_mm"] for r in res["per_seed"]["joint"]]
        ax[0].scatter(s, j, s=18, color=f"C{i}", label=case)
    lim = ax[0].get_xlim()[1]
    ax[0].plot([0, lim], [0, lim], "k--", lw=1)
    ax[0].set(xlabel="sequential pick error (mm)", ylabel="joint pick error (mm)",
              title="pick-point error from the calibration, per seed")  # fmt: skip
    ax[0].legend()
    p, sig = next(iter(results.values()))["_map"]
    sc = ax[1].scatter(1e3 * p[:, 0], 1e3 * p[:, 1], c=sig, cmap="viridis", s=20)
    fig.colorbar(sc, ax=ax[1], label="pick sigma (mm, 3-D)")
    ax[1].set(xlabel="base x (mm)", ylabel="base y (mm)", title="joint pick sigma, last seed",
              aspect="equal")  # fmt: skip
    pts = [c for c in curve if c["refused"] is None]
    if not pts:
        ax[2].set_axis_off()
    ax[2].plot([c["touch_offs"] for c in pts], [c["z_error_mm"] for c in pts], "o-", label="z")
    ax[2].plot([c["touch_offs"] for c in pts], [c["translation_error_mm"] for c in pts], "s-",
               label="|t|")  # fmt: skip
    ax[2].set(xscale="log", xlabel="touch-offs", ylabel="hand-eye translation error (mm)",
              title="SCARA: the joint fit against its touch-offs (0: refused)")  # fmt: skip
    ax[2].legend()
    fig.tight_layout()
    return fig


def run(cfg: Config, *, key) -> ExperimentResult:
    """Run the comparison (module docstring) with PRNG ``key``."""
    k_arm, k_scara, k_curve = jax.random.split(key, 3)
    keys = {"arm": k_arm, "scara": k_scara}
    res = {case: compare(keys[case], cfg, case) for case in cfg.cases}
    curve = touch_curve(k_curve, cfg) if cfg.touch_counts else []
    resolved = [c for c in curve if c["refused"] is None and c["z_error_mm"] < 0.5]
    needed = min((c["touch_offs"] for c in resolved), default=None)
    full = cfg.seeds >= 20
    hold = {
        "joint_no_worse": all(all(r["no_worse"].values()) for r in res.values()),
        "pick_error_better": all(
            (r["pick_error_difference_interval_mm"][0] if full else r["pick_error_difference_mm"])
            > 0 for r in res.values()
        ),
        "sigma_honest": all(
            SIGMA_RATIO[0] <= r["sigma_ratio_joint"] <= SIGMA_RATIO[1] for r in res.values()
        ),
        "scara_touch_offs": None if not curve else needed is not None
        and curve[0]["touch_offs"] == 0 and curve[0]["refused"] is not None,
    }  # fmt: skip
    text = {
        "joint_no_worse": "the joint fit's mean error is no worse than the sequential chain's"
        f" on every parameter ({', '.join(PARAMETERS)}), in both set-ups",
        "pick_error_better": "the joint fit's pick-point error is below the sequential"
        " chain's: " + ("the paired difference's 95 % interval excludes 0" if full else
                        "the mean paired difference is above 0 (fewer than 20 seeds: the"
                        " interval is reported, not claimed)"),
        "sigma_honest": f"std(error / sigma) of the joint picks within {SIGMA_RATIO[0]}"
        f"-{SIGMA_RATIO[1]}",
        "scara_touch_offs": "the SCARA's hand-eye z is refused without touch-offs and"
        " resolved (within 0.5 mm) by touch-offs alone",
    }  # fmt: skip
    claims = {"hold": hold, "text": text}
    rows = []
    for case, r in res.items():
        for m in ("sequential", "joint"):
            rows.append({"set-up": case, "method": m,
                         **{p: round(r[m][p], 4) for p in PARAMETERS},
                         "pick success": f"{r[m]['pick_success_rate']:.3f}"})  # fmt: skip
    md = [
        "## joint fit: sequential vs joint\n",
        f"Synthetic truth (projections of the true chain, not rendered images), {cfg.seeds}"
        f" seeds per set-up, {cfg.n_views} robot views, {cfg.n_touch} touch-offs in"
        f" {cfg.n_bins} bin images; noise {cfg.noise_px} px (target), {cfg.touch_noise_px} px"
        f" (located points), {cfg.touch_sigma_mm} mm (touch-offs), {cfg.pose_noise_deg} deg /"
        f" {cfg.pose_noise_mm} mm (robot). Mean errors over seeds; the pick error is the"
        " calibration's alone (exact pixels), pick success counts picks within"
        f" {cfg.tolerance_mm} mm with the pick's own pixel noise. The SCARA's sequential"
        f" chain gets its height typed with {cfg.height_sigma_mm} mm error.\n",
        table_md(rows) + "\n",
    ]
    for case, r in res.items():
        lo, hi = r["pick_error_difference_interval_mm"]
        md.append(
            f"{case}: pick error sequential - joint {r['pick_error_difference_mm']:.3f} mm"
            f" (95 % interval {lo:.3f} .. {hi:.3f}); joint std(error / sigma)"
            f" {r['sigma_ratio_joint']:.2f} (per axis"
            f" {', '.join(f'{v:.2f}' for v in r['sigma_ratio_per_axis'])}); joint no worse on"
            f" {sum(r['no_worse'].values())} of {len(PARAMETERS)} parameters"
            f" ({', '.join(p for p, ok in r['no_worse'].items() if not ok) or 'all'}"
            f"{' worse' if not all(r['no_worse'].values()) else ''}).\n"
        )
    md.append("SCARA touch-offs (not run)" if not curve else "SCARA touch-offs: " + "; ".join(
        f"{c['touch_offs']}: refused" if c["refused"] else
        f"{c['touch_offs']}: z {c['z_error_mm']:.3f} mm, |t| {c['translation_error_mm']:.3f} mm"
        for c in curve) + f". Needed for z within 0.5 mm: {needed}.\n")  # fmt: skip
    verdict = {None: "not run", True: "holds", False: "NOT MET"}
    md.append("Claims:\n\n" + "\n".join(f"- {text[k]}: {verdict[v]}" for k, v in hold.items())
              + "\n")  # fmt: skip
    fig = figure(res, curve)
    for r in res.values():
        r.pop("_map")
    results = {
        "config": {k: str(v) for k, v in dataclasses.asdict(cfg).items()},
        "cases": res, "touch_curve": curve, "touch_offs_needed": needed, "claims": claims,
    }  # fmt: skip
    metrics = {}
    for case, r in res.items():
        for m in ("sequential", "joint"):
            metrics[f"{case}_handeye_translation_error_mm_{m}"] = metric(
                r[m]["handeye_translation_error_mm"], "mm"
            )
            metrics[f"{case}_pick_error_mm_{m}"] = metric(r[m]["pick_error_mm"], "mm")
            metrics[f"{case}_pick_success_rate_{m}"] = metric(r[m]["pick_success_rate"], "fraction")
        metrics[f"{case}_sigma_ratio_joint"] = metric(r["sigma_ratio_joint"], "ratio")  # fmt: skip
    for m in ("sequential", "joint"):  # the headline names: the arm set-up's figures
        key_t = f"handeye_translation_error_mm_{m}"
        metrics[key_t] = metrics[f"arm_{key_t}"]
        metrics[f"pick_error_mm_{m}"] = metrics[f"arm_pick_error_mm_{m}"]
        metrics[f"pick_success_rate_{m}"] = metrics[f"arm_pick_success_rate_{m}"]
    metrics["sigma_ratio_joint"] = metrics["arm_sigma_ratio_joint"]  # fmt: skip
    return ExperimentResult(
        name=NAME, markdown="\n".join(md), figures={"joint": fig},
        results=results, metrics=metrics,
    )  # fmt: skip
