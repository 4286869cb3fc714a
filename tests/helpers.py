"""Test helpers: independent references (OpenCV, finite differences) and synthetic data.

Nothing here calls the code under test, except ``central_diff_jacobian``, which only
evaluates a function (never its derivative) to build a finite-difference reference.
"""

from collections.abc import Callable

import cv2
import numpy as np

OPENCV_MODELS = ("opencv4", "opencv5", "opencv8", "opencv12", "opencv14")
ALL_MODELS = ("pinhole", *OPENCV_MODELS, "fisheye")
MRCAL_MODELS = {
    "opencv4": "LENSMODEL_OPENCV4",
    "opencv5": "LENSMODEL_OPENCV5",
    "opencv8": "LENSMODEL_OPENCV8",
    "opencv12": "LENSMODEL_OPENCV12",
}
NUM_DISTORTION = {"pinhole": 0, "opencv4": 4, "opencv5": 5, "opencv8": 8, "opencv12": 12}
NUM_DISTORTION |= {"opencv14": 14, "fisheye": 4}

# Half-widths of the uniform draw of each OpenCV coefficient
# k1 k2 p1 p2 k3 k4 k5 k6 s1 s2 s3 s4 tau_x tau_y (k1 is drawn separately, see below).
_OPENCV_SPREAD = np.array(
    [0.0, 0.03, 1e-3, 1e-3, 5e-3, 0.03, 5e-3, 2e-3, 1e-3, 1e-4, 1e-3, 1e-4, 0.01, 0.01]
)
_FISHEYE_SPREAD = np.array([0.05, 0.01, 3e-3, 1e-3])


def points_in_frustum(
    rng: np.random.Generator,
    n: int,
    half_angle_deg: float = 40.0,
    z_range: tuple[float, float] = (0.3, 5.0),
) -> np.ndarray:
    """(n, 3) camera-frame points with atan(x/z), atan(y/z) uniform in +-half_angle, z uniform."""
    a = np.radians(half_angle_deg)
    ax = rng.uniform(-a, a, n)
    ay = rng.uniform(-a, a, n)
    z = rng.uniform(*z_range, n)
    return np.stack([np.tan(ax) * z, np.tan(ay) * z, z], axis=-1)


def camera_matrix(intrinsics: np.ndarray) -> np.ndarray:
    fx, fy, cx, cy = np.asarray(intrinsics[:4], dtype=np.float64)
    return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])


def cv2_project(p_cam: np.ndarray, intrinsics: np.ndarray, lensmodel: str) -> np.ndarray:
    """Reference projection with OpenCV (``cv2.fisheye.projectPoints`` for fisheye)."""
    p = np.ascontiguousarray(p_cam, dtype=np.float64).reshape(-1, 1, 3)
    K = camera_matrix(intrinsics)
    d = np.asarray(intrinsics[4:], dtype=np.float64)
    zero = np.zeros(3)
    if lensmodel == "fisheye":
        q, _ = cv2.fisheye.projectPoints(p, zero, zero, K, d)
    else:
        q, _ = cv2.projectPoints(p, zero, zero, K, d if d.size else None)
    return q.reshape(*np.shape(p_cam)[:-1], 2)


def _min_jacobian_det(intrinsics: np.ndarray, lensmodel: str, half_angle_deg: float) -> float:
    """Smallest det(d q / d(x, y)) / (fx fy) over a grid of the field, from OpenCV's Jacobian.

    With R = I and t = 0, cv2.projectPoints' derivative w.r.t. t equals the derivative w.r.t.
    the point; at z = 1 its x, y columns are d q / d(x, y) of the normalised point.
    """
    t = np.tan(np.radians(half_angle_deg))
    g = np.linspace(-t, t, 41)
    x, y = np.meshgrid(g, g)
    p = np.stack([x.ravel(), y.ravel(), np.ones(x.size)], axis=-1).reshape(-1, 1, 3)
    K = camera_matrix(intrinsics)
    d = np.asarray(intrinsics[4:], dtype=np.float64)
    if lensmodel == "fisheye":
        # fisheye.projectPoints' Jacobian has no translation block: use central differences.
        h = 1e-6
        cols = []
        for i in range(2):
            dp = np.zeros(3)
            dp[i] = h
            qp = cv2.fisheye.projectPoints(p + dp, np.zeros(3), np.zeros(3), K, d)[0]
            qm = cv2.fisheye.projectPoints(p - dp, np.zeros(3), np.zeros(3), K, d)[0]
            cols.append(((qp - qm) / (2 * h)).reshape(-1, 2))
        J = np.stack(cols, axis=-1)
    else:
        _, jac = cv2.projectPoints(p, np.zeros(3), np.zeros(3), K, d)
        J = jac.reshape(-1, 2, jac.shape[-1])[:, :, 3:5]
    return float(np.min(np.linalg.det(J)) / (K[0, 0] * K[1, 1]))


def random_intrinsics(
    rng: np.random.Generator, lensmodel: str, half_angle_deg: float = 40.0
) -> np.ndarray:
    """Realistic ``[fx, fy, cx, cy, *distortion]``: fx, fy in 500-800 px, moderate distortion.

    The draw is repeated until the model is comfortably invertible over the field
    (OpenCV's Jacobian determinant >= 0.3 of the pinhole's), so round trips are well posed.
    """
    for _ in range(100):
        f = rng.uniform(500.0, 800.0, 2)
        c = np.array([640.0, 480.0]) + rng.uniform(-30.0, 30.0, 2)
        n = NUM_DISTORTION[lensmodel]
        if lensmodel == "fisheye":
            d = rng.uniform(-1.0, 1.0, 4) * _FISHEYE_SPREAD
        else:
            d = (rng.uniform(-1.0, 1.0, 14) * _OPENCV_SPREAD)[:n]
            if n:
                d[0] = rng.uniform(-0.15, 0.05)
        intrinsics = np.concatenate([f, c, d])
        if _min_jacobian_det(intrinsics, lensmodel, half_angle_deg) >= 0.3:
            return intrinsics
    raise AssertionError("could not draw well-posed intrinsics")


def central_diff_jacobian(
    f: Callable[[np.ndarray], np.ndarray], x: np.ndarray, h: float | np.ndarray = 1e-6
) -> np.ndarray:
    """float64 central differences: J[..., i] = (f(x + h e_i) - f(x - h e_i)) / (2 h).

    Returns shape f(x).shape + x.shape. ``h`` may be one step per entry of x.
    """
    x = np.asarray(x, dtype=np.float64)
    steps = np.broadcast_to(np.asarray(h, dtype=np.float64), x.shape)
    out_shape = np.shape(f(x))
    J = np.empty(out_shape + (x.size,))
    for i in range(x.size):
        e = np.zeros(x.size)
        e[i] = steps.flat[i]
        e = e.reshape(x.shape)
        J[..., i] = (np.asarray(f(x + e)) - np.asarray(f(x - e))) / (2.0 * steps.flat[i])
    return J.reshape(out_shape + x.shape)


def central_diff_jacobian_batched(
    f_batched: Callable[[np.ndarray], np.ndarray], x: np.ndarray, h: float | np.ndarray = 1e-6
) -> np.ndarray:
    """``central_diff_jacobian`` with one call of a function mapped over a leading axis.

    ``f_batched`` takes a stack of inputs, shape (m,) + x.shape, and returns a stack of
    outputs, shape (m,) + f(x).shape (e.g. ``jax.jit(jax.vmap(f))``).
    """
    x = np.asarray(x, dtype=np.float64)
    steps = np.broadcast_to(np.asarray(h, dtype=np.float64), x.shape).ravel()
    E = (np.eye(x.size) * steps).reshape((x.size,) + x.shape)
    out = np.asarray(f_batched(np.concatenate([x + E, x - E])))
    J = (out[: x.size] - out[x.size :]) / (2.0 * steps.reshape((-1,) + (1,) * (out.ndim - 1)))
    return np.moveaxis(J, 0, -1).reshape(out.shape[1:] + x.shape)


def T_from_rt_reference(rt: np.ndarray) -> np.ndarray:
    """4x4 homogeneous transform from ``rt`` using OpenCV's Rodrigues."""
    T = np.eye(4)
    T[:3, :3] = cv2.Rodrigues(np.asarray(rt[:3], dtype=np.float64))[0]
    T[:3, 3] = rt[3:]
    return T


def random_rotation_vectors(rng: np.random.Generator, n: int) -> np.ndarray:
    """(n, 3) rotation vectors with uniform random axes and angles in (0, pi)."""
    axis = rng.normal(size=(n, 3))
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    return axis * rng.uniform(0.0, np.pi, (n, 1))


def binjax_cmd(*args) -> list[str]:
    """The command line of ``binjax ARGS`` in this interpreter (a fresh process)."""
    import sys

    return [sys.executable, "-c", "import sys; from binjax.cli import main; sys.exit(main())",
            *args]  # fmt: skip


def serve_and_simulate(bundle, images, sim_args, *, timeout_s: float = 600.0):
    """``binjax serve --bundle BUNDLE --images IMAGES --replay`` on a free loopback port, then
    ``binjax robot-sim --connect`` to it with ``sim_args``; the server is stopped after.

    Returns:
        the robot-sim ``subprocess.CompletedProcess`` (text output).
    """
    import socket
    import subprocess
    import time

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    server = subprocess.Popen(
        binjax_cmd("serve", "--bundle", str(bundle), "--port", str(port), "--images",
                   str(images), "--replay"),
        stdout=subprocess.PIPE, stderr=subprocess.PIPE,
    )  # fmt: skip
    try:
        for _ in range(300):  # wait for the listening socket (the server self-tests first)
            with socket.socket() as s:
                if s.connect_ex(("127.0.0.1", port)) == 0:
                    break
            assert server.poll() is None, server.stderr.read().decode()
            time.sleep(0.2)
        return subprocess.run(
            binjax_cmd("robot-sim", "--connect", f"127.0.0.1:{port}", *map(str, sim_args)),
            capture_output=True, text=True, timeout=timeout_s,
        )  # fmt: skip
    finally:
        server.terminate()
        server.wait(timeout=30)
