"""``binjax export | pick | serve | robot-sim``.

``pick``, ``serve`` and ``robot-sim`` import no JAX (``binjax.runtime``: numpy + OpenCV);
``export`` does.
"""

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

from ..errors import InputError


def _hostport(text: str) -> tuple[str, int]:
    host, sep, port = text.rpartition(":")
    if not sep or not port.isdigit() or not host:
        raise InputError(f"expected HOST:PORT, got {text!r} (e.g. 127.0.0.1:30002)")
    if not 1 <= int(port) <= 65535:
        raise InputError(f"port {int(port)} in {text!r} is out of range; use 1-65535")
    return host.strip("[]"), int(port)


def _export(args) -> int:
    from ..export import export_from_run

    overrides = {}
    if args.pipeline:
        try:
            config = json.loads(args.config or "{}")
        except json.JSONDecodeError as err:
            raise InputError(f"--config is not JSON ({err}); give an object like '{{}}'") from err
        if not isinstance(config, dict):
            raise InputError(f"--config must be a JSON object, got {type(config).__name__}")
        overrides["pipeline"] = {"kind": args.pipeline, "config": config}
    if args.view_pose:
        try:
            view = json.loads(Path(args.view_pose).read_text())
        except OSError as err:
            raise InputError(f"--view-pose {args.view_pose}: {err.strerror}") from err
        except json.JSONDecodeError as err:
            raise InputError(f"--view-pose {args.view_pose} is not JSON ({err})") from err
        overrides["transforms"] = {"T_base_flange": view}
    if args.box:
        overrides["safety"] = {
            "box_min_m": args.box[:3],
            "box_max_m": args.box[3:],
            "approach_height_m": args.approach_height,
            "max_age_s": args.max_age,
        }
    golden = None
    if args.golden:
        from ..runtime import read_gray

        golden = tuple(read_gray(p) for p in args.golden)
    out = export_from_run(
        args.from_dirs,
        args.out,
        overrides=overrides,
        cameras_from=args.cameras,
        golden_pair=golden,
        max_sigma_mm=args.max_sigma_mm,
        signing_key=_key(args),
        force=args.force,
    )
    print(f"wrote {out}")
    return 0


def _max_age(text: str | None) -> float | None:
    """``--max-age``: None (the bundle's), or seconds > 0 (``inf`` to replay recordings)."""
    if text is None:
        return None
    try:
        v = float(text)
    except ValueError:
        v = math.nan
    if not v > 0:
        raise InputError(f"--max-age must be a number of seconds > 0 or 'inf', got {text!r}")
    return v


def _key(args) -> bytes | None:
    from ..runtime import load_key

    return load_key(args.key_file) if getattr(args, "key_file", None) else None


def _picker(args, *, self_test: bool = True):
    """The bundle's Picker; with ``self_test`` the golden pair must pass first (else
    InputError: no pose is computed from a bundle that fails it)."""
    from ..runtime import Picker, read_bundle

    max_age = _max_age(args.max_age)
    picker = Picker(read_bundle(args.bundle, signing_key=_key(args)), max_age_s=max_age)
    if self_test:
        st = picker.self_test()
        if not st["ok"]:
            raise InputError(f"the bundle's golden pair fails its self-test: {st['message']}")
    return picker


def _pick(args) -> int:
    from ..runtime import check_pose_format, pose_to_wire, read_image

    fmt = check_pose_format(args.pose_format)
    send_to = _hostport(args.send) if args.send else None  # checked before any work
    picker = _picker(args)
    left, right = (read_image(p, colour=picker.colour) for p in (args.left, args.right))
    t = Path(args.left).stat().st_mtime if args.capture_time is None else args.capture_time
    pick = picker.pick(left, right, capture_time=t)
    out = {k: pick[k] for k in ("ok", "reason", "capture_time", "age_s", "objects_remaining")}
    if pick["T_base_tool"] is not None:
        out["pose"] = pose_to_wire(pick["T_base_tool"], fmt)
        out["pose_format"] = fmt
    print(json.dumps(out))
    if args.send:
        if not pick["ok"]:
            print(f"binjax: not sent: {pick['reason']}", file=sys.stderr)
            return 1
        import socket

        host, port = send_to
        try:
            with socket.create_connection((host, port), timeout=5) as s:
                s.sendall((json.dumps({"v": 1, "seq": 1, "type": "PICK", **out}) + "\n").encode())
        except OSError as err:
            raise InputError(f"--send {args.send}: {err}") from err
    return 0 if pick["ok"] else 1


def _token(args) -> str | None:
    """The shared secret: ``--token``, else ``--token-file``, else ``$BINJAX_TOKEN``, else None."""
    if args.token is not None:
        if not args.token:
            raise InputError("--token is empty; pass the shared secret (or use --token-file)")
        return args.token
    if args.token_file is not None:
        try:
            tok = Path(args.token_file).read_text().strip()
        except (OSError, UnicodeDecodeError) as err:
            why = getattr(err, "strerror", None) or "not UTF-8 text"
            raise InputError(
                f"--token-file {args.token_file}: cannot read it ({why}); pass a readable file"
                " holding the shared secret"
            ) from err
        if not tok:
            raise InputError(f"--token-file {args.token_file} is empty; write the secret into it")
        return tok
    return os.environ.get("BINJAX_TOKEN", "").strip() or None


def _serve(args) -> int:
    from ..runtime import DirectorySource, PickServer, PickService

    # the cheap checks first: nothing is loaded or started before them
    _max_age(args.max_age)
    token = _token(args)
    if args.state:
        PickService.check_journal(args.state)
    picker = _picker(args)  # runs the bundle's self-test
    source = DirectorySource(picker, args.images, replay=args.replay)
    service = PickService(source, max_age_s=picker.max_age_s, journal=args.state)
    srv = PickServer(
        service,
        host=args.host,
        port=args.port,
        token=token,
        idle_timeout_s=args.idle_timeout,
        auth_timeout_s=args.auth_timeout,
    ).start()
    host, port = srv.address
    print(f"binjax serve: listening on {host}:{port} (Ctrl-C stops)", file=sys.stderr, flush=True)
    try:
        srv.serve_forever()
    finally:
        service.close()
    return 0


def _robot_sim(args) -> int:
    from ..runtime import RobotSim, load_truth

    host, port = _hostport(args.connect)
    token = _token(args)
    truth = load_truth(args.bin_from)
    sim = RobotSim(
        host,
        port,
        truth=truth,
        robot=args.robot,
        pose_format=args.pose_format,
        token=token,
        misbehave=args.misbehave or (),
        every=args.every,
        belt_velocity_m_s=args.belt,
        reach_s=args.reach,
    )
    t0 = time.monotonic()
    try:
        res = sim.run(max_picks=args.n, idle_s=args.idle)
    except OSError as err:
        raise InputError(f"robot-sim: cannot reach {args.connect}: {err}") from err
    summary = {k: v for k, v in res.items() if k not in ("picks", "no_picks")}
    summary.update(
        n_picks=len(res["picks"]),
        n_no_picks=len(res["no_picks"]),
        wall_s=round(time.monotonic() - t0, 3),
    )
    print(json.dumps(summary))
    if args.log:
        Path(args.log).write_text(json.dumps(res, indent=1) + "\n")
    return 0 if not res["anomalies"] and not res["duplicates"] else 1


# -- argparse types of serve / robot-sim: a bad value is one line on stderr, exit status 2 --
def _port_arg(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not a port number; use 0-65535 (0: any free port)"
        ) from None
    if not 0 <= n <= 65535:
        raise argparse.ArgumentTypeError(f"{n} is out of range; use 0-65535 (0: any free port)")
    return n


def _seconds_arg(*, allow_inf: bool = False, allow_zero: bool = False):
    def parse(text: str) -> float:
        try:
            x = float(text)
        except ValueError:
            x = math.nan
        if (
            math.isnan(x)
            or x < 0
            or (x == 0 and not allow_zero)
            or (x == math.inf and not allow_inf)
        ):
            what = "> 0" if not allow_zero else ">= 0"
            raise argparse.ArgumentTypeError(
                f"{text!r} is not a time in seconds; use a number {what}"
                + (" or 'inf'" if allow_inf else "")
            )
        return x

    parse.__name__ = "seconds"
    return parse


def _count_arg(text: str) -> int:
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise argparse.ArgumentTypeError(f"{text!r} is not a count; use an integer >= 1")
    return n


def _hostport_arg(text: str) -> str:
    try:
        _, port = _hostport(text)
    except InputError as err:
        raise argparse.ArgumentTypeError(str(err)) from None
    if not 1 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"port {port} in {text!r} is out of range; use 1-65535")
    return text


def _one_line_errors(parser) -> None:
    """Make ``parser`` report a bad option in one stderr line (no usage block), status 2."""

    def error(message: str):
        parser.exit(2, f"{parser.prog}: error: {message} (see {parser.prog} --help)\n")

    parser.error = error


def _token_options(parser, what: str) -> None:
    g = parser.add_mutually_exclusive_group()
    g.add_argument("--token", help=f"{what} (visible in ps: prefer --token-file or $BINJAX_TOKEN)")
    g.add_argument(
        "--token-file",
        metavar="PATH",
        help="read the shared secret from this file (surrounding whitespace stripped)",
    )


def add_runtime_parsers(subparsers) -> None:
    """Add ``export``, ``pick``, ``serve`` and ``robot-sim`` to binjax's argparse subparsers.

    Args:
        subparsers: the object ``ArgumentParser.add_subparsers()`` returned.
    """
    from ..runtime import POSE_FORMATS

    e = subparsers.add_parser("export", help="write an export bundle from run directories")
    e.add_argument(
        "--from",
        dest="from_dirs",
        action="append",
        required=True,
        help="a directory binjax reproduce / calibrate / handeye wrote (repeatable)",
    )
    e.add_argument("--out", required=True, help="bundle directory or FILE.zip")
    e.add_argument(
        "--cameras",
        metavar="FOLDER",
        help="the folder whose cameras the bundle ships (needed when two --from folders carry"
        " cameras)",
    )
    e.add_argument("--pipeline", help="pipeline kind when no --from gives one (e.g. blob_stereo)")
    e.add_argument("--config", help="the pipeline config as a JSON object")
    e.add_argument("--view-pose", help="JSON file: the 4x4 T_base_flange at capture (m)")
    e.add_argument(
        "--box",
        type=float,
        nargs=6,
        metavar=("X0", "Y0", "Z0", "X1", "Y1", "Z1"),
        help="safety box in the base frame (m)",
    )
    e.add_argument("--approach-height", type=float, default=0.1, help="m (default 0.1)")
    e.add_argument("--max-age", type=float, default=1.0, help="s (default 1)")
    e.add_argument(
        "--max-sigma-mm",
        type=float,
        metavar="MM",
        help="the gripper's tolerance: refuse picks whose 1-sigma (from a binjax joint"
        " --from's sigma map) exceeds it",
    )
    e.add_argument(
        "--golden",
        nargs=2,
        metavar=("LEFT", "RIGHT"),
        help="a stereo pair of the cameras for the bundle's self-test, when no --from holds one"
        " (its expected pick is the runtime's at export)",
    )
    e.add_argument("--key-file", help="sign the manifest with this key (HMAC-SHA256)")
    e.add_argument("--force", action="store_true", help="replace an existing --out")
    e.set_defaults(func=_export)

    def common(p):
        p.add_argument("--bundle", required=True, help="bundle directory or .zip")
        p.add_argument("--key-file", help="the key the bundle was signed with (HMAC-SHA256)")
        p.add_argument(
            "--max-age",
            help="refuse images older than this (s; 'inf' to replay);"
            " default the bundle's safety.max_age_s",
        )

    p = subparsers.add_parser("pick", help="one pick from a stereo pair, printed as JSON")
    common(p)
    p.add_argument("--left", required=True)
    p.add_argument("--right", required=True)
    p.add_argument("--pose-format", default="mm_zyz_deg", choices=POSE_FORMATS)
    p.add_argument("--capture-time", type=float, help="s since the epoch (default: file mtime)")
    p.add_argument("--send", metavar="HOST:PORT", help="also send it as one PICK line")
    p.set_defaults(func=_pick, uses_jax=False)

    s = subparsers.add_parser("serve", help="serve picks to a robot that connects (TCP)")
    _one_line_errors(s)
    common(s)
    s.add_argument("--host", default="127.0.0.1", help="interface (default 127.0.0.1)")
    s.add_argument("--port", type=_port_arg, required=True, help="TCP port, 0-65535 (0: any)")
    s.add_argument("--images", required=True, help="directory of NAME-left.png / NAME-right.png")
    _token_options(s, "shared secret (required when --host is not loopback)")
    s.add_argument(
        "--state",
        help="journal file: survive restarts without losing picks (its folder must exist)",
    )
    s.add_argument(
        "--replay", action="store_true", help="recorded images: capture time = when a pair is read"
    )
    s.add_argument("--idle-timeout", type=_seconds_arg(), default=30.0, help="s (default 30)")
    s.add_argument(
        "--auth-timeout",
        type=_seconds_arg(),
        default=5.0,
        help="with a token: close a connection without a good HELLO after this (s, default 5)",
    )
    s.set_defaults(func=_serve, uses_jax=False)

    r = subparsers.add_parser("robot-sim", help="a simulated robot client on the link")
    _one_line_errors(r)
    r.add_argument("--connect", required=True, metavar="HOST:PORT", type=_hostport_arg)
    r.add_argument("--bin-from", required=True, help="a binjax synth bin directory (truth.json)")
    r.add_argument("--robot", default="sim")
    r.add_argument("--pose-format", default="mm_zyz_deg", choices=POSE_FORMATS)
    _token_options(r, "the shared secret sent in HELLO")
    r.add_argument("--n", type=_count_arg, help="stop after this many picks")
    r.add_argument(
        "--idle",
        type=_seconds_arg(allow_zero=True),
        default=2.0,
        help="stop after this long without picks (s)",
    )
    r.add_argument(
        "--misbehave",
        action="append",
        choices=(
            "slow",
            "disconnect",
            "garbage",
            "duplicate_seq",
            "drop_before_result",
            "oversized",
        ),
    )
    r.add_argument("--every", type=_count_arg, default=3, help="misbehave every N-th request")
    r.add_argument(
        "--belt",
        nargs=3,
        type=float,
        metavar=("VX", "VY", "VZ"),
        help="the objects ride a belt at this velocity (m/s, base frame): the robot tracks"
        " each pick's belt_velocity from its pose_time and is judged against the moved truth",
    )
    r.add_argument(
        "--reach",
        type=_seconds_arg(allow_zero=True),
        default=0.0,
        help="on a belt: s from a PICK's arrival to the cup touching (default 0)",
    )
    r.add_argument("--log", help="write every pick and its check as JSON here")
    r.set_defaults(func=_robot_sim, uses_jax=False)
