"""binjax.lie against OpenCV, mrcal, 4x4 matrix algebra and float64 central differences."""

import cv2
import jax
import jax.numpy as jnp
import mrcal
import numpy as np
import pytest
from helpers import T_from_rt_reference, central_diff_jacobian_batched, random_rotation_vectors

from binjax.lie import (
    R_from_r,
    T_from_rt,
    compose_rt,
    invert_rt,
    r_from_R,
    rotate_point_r,
    rt_from_T,
    transform_point_rt,
)

pytestmark = pytest.mark.usefixtures("strict_dtype_promotion")

ATOL = 1e-14  # parity with OpenCV / mrcal (results are O(1))
FD_STEP = 1e-6
FD_ATOL = 1e-7  # central differences: O(h^2) truncation + O(eps / h) rounding, both << 1e-7

_AXES = np.array(
    [
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
        [1.0, 1.0, 1.0],
        [0.6, 0.0, -0.8],
        [-0.3, 0.5, 0.2],
    ]
)
_AXES /= np.linalg.norm(_AXES, axis=-1, keepdims=True)


def _special_rotation_vectors() -> np.ndarray:
    """Zero, tiny, small, around the Taylor switch, near pi and exactly pi, about several axes."""
    angles = [1e-12, 1e-9, 1e-6, 5e-5, 1e-4, 2e-4, 1e-2, np.pi - 0.1, np.pi - 1e-3]
    angles += [np.pi - 1e-6, np.pi - 1e-9, np.pi]
    r = [np.zeros(3)] + [a * n for a in angles for n in _AXES]
    return np.array(r)


SPECIAL_R = _special_rotation_vectors()
RNG_R = random_rotation_vectors(np.random.default_rng(0), 200)


# Value tests run the functions jitted and vmapped over many items (jit == eager and
# vmap == loop are tested at the end of this file); eager op-by-op dispatch is slow.
_R_from_r = jax.jit(jax.vmap(R_from_r))
_r_from_R = jax.jit(jax.vmap(r_from_R))
_rotate_point_r = jax.jit(jax.vmap(rotate_point_r))
_T_from_rt = jax.jit(jax.vmap(T_from_rt))
_rt_from_T = jax.jit(jax.vmap(rt_from_T))
_compose_rt = jax.jit(jax.vmap(compose_rt))
_invert_rt = jax.jit(jax.vmap(invert_rt))
_transform_point_rt = jax.jit(jax.vmap(transform_point_rt))


def _np(f, *args):
    return np.asarray(f(*(jnp.asarray(np.asarray(a, dtype=np.float64)) for a in args)))


def _random_rt(rng: np.random.Generator, n: int) -> np.ndarray:
    return np.concatenate([random_rotation_vectors(rng, n), rng.uniform(-2, 2, (n, 3))], axis=-1)


# ---------------------------------------------------------------------------------------------
# values
#
# mrcal is exact to ~1e-16 for R_from_r, but its transform_point_rt / invert_rt lose a few
# digits at small angles (~1e-12 at 1e-6 rad) and its r_from_R near pi (~1e-10 at pi - 1e-6);
# OpenCV's inverse Rodrigues returns 0 below sin(angle) = 1e-5 and is off by ~1e-6 at
# pi - 1e-6. The tolerances below follow; synthetic truth is checked to ~1e-14 throughout.

ALL_R = np.concatenate([SPECIAL_R, RNG_R])


def test_R_from_r_matches_opencv_and_mrcal():
    R = _np(_R_from_r, ALL_R)
    for r, got in zip(ALL_R, R, strict=True):
        np.testing.assert_allclose(got, cv2.Rodrigues(r)[0], rtol=0, atol=ATOL, err_msg=f"{r}")
        np.testing.assert_allclose(got, mrcal.R_from_r(r), rtol=0, atol=ATOL, err_msg=f"{r}")


def test_R_from_r_is_a_rotation():
    R = _np(_R_from_r, ALL_R)
    eye = np.broadcast_to(np.eye(3), R.shape)
    np.testing.assert_allclose(R @ np.swapaxes(R, -1, -2), eye, rtol=0, atol=ATOL)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, rtol=0, atol=ATOL)


def test_R_from_r_exact_values():
    """Synthetic truth: zero, a quarter turn about z, and half turns R = 2 n n^T - I."""
    np.testing.assert_array_equal(np.asarray(R_from_r(jnp.zeros(3))), np.eye(3))
    R = np.asarray(R_from_r(jnp.array([0.0, 0.0, np.pi / 2])))
    np.testing.assert_allclose(R, [[0, -1, 0], [1, 0, 0], [0, 0, 1]], rtol=0, atol=ATOL)
    R = _np(_R_from_r, np.pi * _AXES)
    ref = 2 * np.einsum("ni,nj->nij", _AXES, _AXES) - np.eye(3)
    np.testing.assert_allclose(R, ref, rtol=0, atol=ATOL)


def test_r_from_R_matches_opencv_generic():
    """Away from 0 and pi, where cv2.Rodrigues' inverse is exact to ~1e-15."""
    rng = np.random.default_rng(1)
    axis = rng.normal(size=(200, 3))
    axis /= np.linalg.norm(axis, axis=-1, keepdims=True)
    r_true = axis * rng.uniform(0.01, np.pi - 0.01, (200, 1))
    R = np.array([cv2.Rodrigues(r)[0] for r in r_true])
    got = _np(_r_from_R, R)
    ref = np.array([cv2.Rodrigues(m)[0].ravel() for m in R])
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12)
    np.testing.assert_allclose(got, r_true, rtol=0, atol=1e-12)


def test_r_from_R_special_angles():
    """Zero, tiny, near-pi and pi, about several axes: vs synthetic truth and mrcal.r_from_R.

    At exactly pi (and within float64 of it) the sign of the axis is ambiguous, so the answer
    is compared through R_from_r(r_from_R(R)) == R, |r| == pi and r parallel to the axis.
    """
    R = np.array([mrcal.R_from_r(r) for r in SPECIAL_R])
    got = _np(_r_from_R, R)
    assert np.all(np.isfinite(got))
    for r, m, g in zip(SPECIAL_R, R, got, strict=True):
        msg = f"r = {r!r}"
        angle = np.linalg.norm(r)
        assert np.linalg.norm(g) <= np.pi + 1e-15, msg
        np.testing.assert_allclose(_np(R_from_r, g), m, rtol=0, atol=ATOL, err_msg=msg)
        np.testing.assert_allclose(np.linalg.norm(g), angle, rtol=0, atol=1e-12, err_msg=msg)
        if angle < np.pi - 1e-7:
            np.testing.assert_allclose(g, r, rtol=1e-12, atol=1e-15, err_msg=msg)
            np.testing.assert_allclose(g, mrcal.r_from_R(m), rtol=1e-12, atol=1e-9, err_msg=msg)
        else:
            n = r / angle
            np.testing.assert_allclose(abs(g @ n), np.linalg.norm(g), atol=1e-6, err_msg=msg)


def test_r_from_R_exact_half_turns():
    R = 2 * np.einsum("ni,nj->nij", _AXES, _AXES) - np.eye(3)
    got = _np(_r_from_R, R)
    np.testing.assert_allclose(np.linalg.norm(got, axis=-1), np.pi, rtol=0, atol=1e-14)
    np.testing.assert_allclose(np.abs(got), np.pi * np.abs(_AXES), rtol=0, atol=1e-12)
    np.testing.assert_allclose(_np(_R_from_r, got), R, rtol=0, atol=ATOL)


def test_r_from_R_identity_is_zero():
    np.testing.assert_array_equal(np.asarray(r_from_R(jnp.eye(3))), np.zeros(3))


def test_rotate_point_r_matches_matrix_product():
    rng = np.random.default_rng(2)
    p = rng.normal(size=ALL_R.shape)
    got = _np(_rotate_point_r, ALL_R, p)
    ref = np.array([cv2.Rodrigues(r)[0] @ x for r, x in zip(ALL_R, p, strict=True)])
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-14)


def test_T_from_rt_and_back():
    rng = np.random.default_rng(3)
    rt = _random_rt(rng, 100)
    T = _np(_T_from_rt, rt)
    np.testing.assert_allclose(T, [T_from_rt_reference(x) for x in rt], rtol=0, atol=ATOL)
    np.testing.assert_allclose(_np(_rt_from_T, T), rt, rtol=0, atol=1e-12)
    np.testing.assert_allclose(_np(_rt_from_T, T[:, :3]), rt, rtol=0, atol=1e-12)  # 3x4 too


def _rt_cases(rng: np.random.Generator, n: int) -> np.ndarray:
    return np.concatenate([_random_rt(rng, n), np.c_[SPECIAL_R, rng.normal(size=SPECIAL_R.shape)]])


def test_transform_point_rt_matches_mrcal_and_matrices():
    rng = np.random.default_rng(4)
    rt = _rt_cases(rng, 100)
    p = rng.uniform(-3, 3, (len(rt), 3))
    got = _np(_transform_point_rt, rt, p)
    np.testing.assert_allclose(got, mrcal.transform_point_rt(rt, p), rtol=0, atol=1e-11)
    ref = np.array([(T_from_rt_reference(a) @ np.r_[b, 1])[:3] for a, b in zip(rt, p, strict=True)])
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-14)


def test_compose_rt_matches_mrcal_and_matrices():
    """Compared as transforms (R and t): at pi a rotation vector has two spellings."""
    rng = np.random.default_rng(5)
    special = np.c_[SPECIAL_R, rng.normal(size=SPECIAL_R.shape)]
    a = np.concatenate([_random_rt(rng, 200), special, special, np.zeros((1, 6))])
    b = np.concatenate([_random_rt(rng, 200), special[::-1], -special, np.zeros((1, 6))])
    got = _np(_compose_rt, a, b)
    ref = mrcal.compose_rt(a, b)
    T_ref = np.array(
        [T_from_rt_reference(x) @ T_from_rt_reference(y) for x, y in zip(a, b, strict=True)]
    )
    T_got = np.array([T_from_rt_reference(x) for x in got])
    np.testing.assert_allclose(T_got, T_ref, rtol=0, atol=1e-12)
    np.testing.assert_allclose(T_got, [T_from_rt_reference(x) for x in ref], rtol=0, atol=1e-11)
    away_from_pi = np.linalg.norm(ref[:, :3], axis=-1) < np.pi - 1e-3
    np.testing.assert_allclose(got[away_from_pi], ref[away_from_pi], rtol=0, atol=1e-11)
    # rt o (-rt) is the identity (exactly zero rotation vector)
    np.testing.assert_allclose(got[-len(special) - 1 : -1, :3], 0.0, rtol=0, atol=1e-14)


def test_invert_rt_matches_mrcal_and_matrices():
    rng = np.random.default_rng(6)
    rt = _rt_cases(rng, 200)
    got = _np(_invert_rt, rt)
    np.testing.assert_allclose(got, mrcal.invert_rt(rt), rtol=0, atol=1e-11)
    T_inv = np.linalg.inv([T_from_rt_reference(x) for x in rt])
    np.testing.assert_allclose([T_from_rt_reference(x) for x in got], T_inv, rtol=0, atol=1e-13)
    ident = _np(_compose_rt, rt, got)  # rt o rt^-1 = identity
    np.testing.assert_allclose(ident, np.zeros_like(ident), rtol=0, atol=1e-12)


# ---------------------------------------------------------------------------------------------
# gradients
#
# Forward (jacfwd) and reverse (grad) mode against float64 central differences (step 1e-6,
# absolute tolerance 1e-7), including zero rotation and both sides of the Taylor switch.
# mrcal's analytic gradients are a second reference; they drop higher-order terms at small
# angles (errors ~1e-11 at 1e-6 rad in R_from_r, ~|r| |t| / 2 in compose_rt), so they are
# compared only where exact. Jacobians are jitted once at module level (compile time).

MRCAL_GRAD_ATOL = 1e-10

GRAD_R_POINTS = np.array(
    [
        np.zeros(3),
        [1e-12, -2e-12, 3e-12],
        [1e-6, 2e-6, -1e-6],
        [3e-5, -4e-5, 5e-5],  # inside the Taylor branch, close to the switch
        [1e-4, 1e-4, 1e-4],  # just outside it
        [0.3, -0.2, 0.7],
        [-1.1, 0.4, 2.0],
        (np.pi - 1e-3) * _AXES[4],
    ]
)
_W33 = np.random.default_rng(7).normal(size=(3, 3))
_W3 = np.array([0.3, -1.2, 0.8])
_W6 = np.arange(1.0, 7.0)


def _fd(f_batched, x, h=FD_STEP):
    return central_diff_jacobian_batched(lambda v: _np(f_batched, v), x, h)


_jac_R_from_r = jax.jit(jax.jacfwd(R_from_r))
_grad_R_from_r = jax.jit(jax.grad(lambda v: jnp.sum(R_from_r(v) * _W33)))
_jac_r_from_R = jax.jit(jax.jacfwd(r_from_R))
_grad_r_from_R = jax.jit(jax.grad(lambda M: r_from_R(M) @ _W3))
_jac_roundtrip = jax.jit(jax.jacfwd(lambda v: r_from_R(R_from_r(v))))
_jac_compose = jax.jit(jax.jacfwd(compose_rt, argnums=(0, 1)))
_grad_compose = jax.jit(jax.grad(lambda x, y: compose_rt(x, y) @ _W6, argnums=(0, 1)))
_compose_a = jax.jit(jax.vmap(compose_rt, in_axes=(0, None)))
_compose_b = jax.jit(jax.vmap(compose_rt, in_axes=(None, 0)))
_transform_rt = jax.jit(jax.vmap(transform_point_rt, in_axes=(0, None)))
_jac_invert = jax.jit(jax.jacfwd(invert_rt))
_jac_transform = jax.jit(jax.jacfwd(transform_point_rt, argnums=(0, 1)))
_jac_T_from_rt = jax.jit(jax.jacfwd(T_from_rt))
_jac_rt_from_T = jax.jit(jax.jacfwd(rt_from_T))


@pytest.mark.parametrize("r", GRAD_R_POINTS, ids=lambda r: f"{r}")
def test_R_from_r_jacobian(r):
    J = _np(_jac_R_from_r, r)  # (3, 3, 3)
    assert np.all(np.isfinite(J))
    np.testing.assert_allclose(J, _fd(_R_from_r, r), rtol=0, atol=FD_ATOL)
    _, dR_dr = mrcal.R_from_r(r, get_gradients=True)
    np.testing.assert_allclose(J, dR_dr, rtol=0, atol=MRCAL_GRAD_ATOL)
    g = _np(_grad_R_from_r, r)
    np.testing.assert_allclose(g, np.einsum("ij,ijk->k", _W33, J), rtol=0, atol=1e-12)


R_GRAD_POINTS = [
    np.eye(3),
    mrcal.R_from_r(np.array([1e-6, -2e-6, 3e-6])),
    mrcal.R_from_r(np.array([1e-3, 2e-3, -1e-3])),
    mrcal.R_from_r(np.array([0.3, -0.2, 0.7])),
    mrcal.R_from_r(np.array([-1.1, 0.4, 2.0])),
    mrcal.R_from_r((np.pi - 0.05) * _AXES[5]),  # near-pi branch (cos < -0.99)
]


@pytest.mark.parametrize("R", R_GRAD_POINTS, ids=range(len(R_GRAD_POINTS)))
def test_r_from_R_jacobian(R):
    """d r / d R over all 9 entries (the formula extends off SO(3)), vs central differences."""
    J = _np(_jac_r_from_R, R)  # (3, 3, 3)
    assert np.all(np.isfinite(J))
    np.testing.assert_allclose(J, _fd(_r_from_R, R), rtol=0, atol=FD_ATOL)
    g = _np(_grad_r_from_R, R)
    assert np.all(np.isfinite(g))
    np.testing.assert_allclose(g, np.einsum("i,ijk->jk", _W3, J), rtol=0, atol=1e-12)


def test_r_from_R_gradient_finite_at_exact_half_turns():
    """R = 2 n n^T - I exactly (e.g. diag(1, -1, -1)): no antisymmetric part at all.

    The rotation vector jumps between +-pi n there, so only finiteness is asserted.
    """
    R = 2 * np.einsum("ni,nj->nij", _AXES, _AXES) - np.eye(3)
    for M in R:
        assert np.all(np.isfinite(_np(_jac_r_from_R, M))), M
        assert np.all(np.isfinite(_np(_grad_r_from_R, M))), M
        T = np.eye(4)
        T[:3, :3] = M
        assert np.all(np.isfinite(_np(_jac_rt_from_T, T))), M


@pytest.mark.parametrize("r", GRAD_R_POINTS, ids=lambda r: f"{r}")
def test_r_from_R_of_R_from_r_has_identity_jacobian(r):
    np.testing.assert_allclose(_np(_jac_roundtrip, r), np.eye(3), rtol=0, atol=1e-9)


COMPOSE_POINTS = [
    (np.zeros(6), np.zeros(6)),
    (np.r_[0.0, 0.0, 0.0, 0.1, -0.2, 0.3], np.r_[0.0, 0.0, 0.0, 1.0, 2.0, -1.0]),
    (np.r_[1e-7, 0, -1e-7, 0.1, 0, 0], np.r_[0, 2e-7, 0, 0, 0.5, 0]),
    (np.r_[0.3, -0.2, 0.7, 0.1, -0.2, 0.3], np.r_[-1.1, 0.4, 2.0, 1.0, 2.0, -1.0]),
    (np.r_[0.3, -0.2, 0.7, 0.1, -0.2, 0.3], np.r_[-0.3, 0.2, -0.7, 1.0, 2.0, -1.0]),  # -> R = I
]


@pytest.mark.parametrize("a,b", COMPOSE_POINTS, ids=range(len(COMPOSE_POINTS)))
def test_compose_rt_jacobian(a, b):
    Ja, Jb = (np.asarray(J) for J in _jac_compose(jnp.asarray(a), jnp.asarray(b)))
    assert np.all(np.isfinite(Ja)) and np.all(np.isfinite(Jb))
    fd_a = central_diff_jacobian_batched(lambda x: _np(_compose_a, x, b), a, FD_STEP)
    fd_b = central_diff_jacobian_batched(lambda x: _np(_compose_b, a, x), b, FD_STEP)
    np.testing.assert_allclose(Ja, fd_a, rtol=0, atol=FD_ATOL)
    np.testing.assert_allclose(Jb, fd_b, rtol=0, atol=FD_ATOL)
    angles = np.linalg.norm([a[:3], b[:3]], axis=-1)
    if np.all((angles == 0) | (angles > 1e-3)):
        _, dA, dB = mrcal.compose_rt(a, b, get_gradients=True)
        np.testing.assert_allclose(Ja, dA, rtol=0, atol=MRCAL_GRAD_ATOL)
        np.testing.assert_allclose(Jb, dB, rtol=0, atol=MRCAL_GRAD_ATOL)
    ga, gb = (np.asarray(g) for g in _grad_compose(jnp.asarray(a), jnp.asarray(b)))
    assert np.all(np.isfinite(ga)) and np.all(np.isfinite(gb))
    np.testing.assert_allclose(ga, _W6 @ Ja, rtol=0, atol=1e-12)
    np.testing.assert_allclose(gb, _W6 @ Jb, rtol=0, atol=1e-12)


@pytest.mark.parametrize("rt", [np.zeros(6), np.r_[0.3, -0.2, 0.7, 0.1, -0.2, 0.3]], ids=range(2))
def test_invert_transform_T_jacobians(rt):
    p = np.array([0.4, -1.3, 2.2])
    J = _np(_jac_invert, rt)
    assert np.all(np.isfinite(J))
    np.testing.assert_allclose(J, _fd(_invert_rt, rt), rtol=0, atol=FD_ATOL)
    _, dinv = mrcal.invert_rt(rt, get_gradients=True)
    np.testing.assert_allclose(J, dinv, rtol=0, atol=MRCAL_GRAD_ATOL)

    Jrt, Jp = (np.asarray(J) for J in _jac_transform(jnp.asarray(rt), jnp.asarray(p)))
    _, drt, dp = mrcal.transform_point_rt(rt, p, get_gradients=True)
    np.testing.assert_allclose(Jrt, drt, rtol=0, atol=MRCAL_GRAD_ATOL)
    np.testing.assert_allclose(Jp, dp, rtol=0, atol=MRCAL_GRAD_ATOL)
    fd = central_diff_jacobian_batched(lambda x: _np(_transform_rt, x, p), rt, FD_STEP)
    np.testing.assert_allclose(Jrt, fd, rtol=0, atol=FD_ATOL)

    JT = _np(_jac_T_from_rt, rt)
    np.testing.assert_allclose(JT, _fd(_T_from_rt, rt), rtol=0, atol=FD_ATOL)
    T = T_from_rt_reference(rt)
    Jback = _np(_jac_rt_from_T, T)
    assert np.all(np.isfinite(Jback))
    np.testing.assert_allclose(Jback, _fd(_rt_from_T, T), rtol=0, atol=FD_ATOL)


# ---------------------------------------------------------------------------------------------
# jit / vmap


def _lie_cases():
    rng = np.random.default_rng(8)
    n = 16
    r = np.concatenate([SPECIAL_R[::7], random_rotation_vectors(rng, n)])[:n]
    rt = np.c_[r, rng.normal(size=(n, 3))]
    rt2 = _random_rt(rng, n)
    p = rng.normal(size=(n, 3))
    R = np.array([cv2.Rodrigues(v)[0] for v in r])
    T = np.array([T_from_rt_reference(v) for v in rt])
    return {
        "R_from_r": (R_from_r, (r,)),
        "r_from_R": (r_from_R, (R,)),
        "rotate_point_r": (rotate_point_r, (r, p)),
        "T_from_rt": (T_from_rt, (rt,)),
        "rt_from_T": (rt_from_T, (T,)),
        "compose_rt": (compose_rt, (rt, rt2)),
        "invert_rt": (invert_rt, (rt,)),
        "transform_point_rt": (transform_point_rt, (rt, p)),
    }


LIE_CASES = _lie_cases()


@pytest.mark.parametrize("name", list(LIE_CASES))
def test_jit_and_vmap_match_eager(name):
    f, batched = LIE_CASES[name]
    args = [jnp.asarray(a) for a in batched]
    loop = np.stack([np.asarray(f(*(a[i] for a in args))) for i in range(args[0].shape[0])])
    jitted = jax.jit(f)
    jit_loop = np.stack([np.asarray(jitted(*(a[i] for a in args))) for i in range(len(loop))])
    np.testing.assert_allclose(jit_loop, loop, rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(np.asarray(jax.vmap(f)(*args)), loop, rtol=1e-14, atol=1e-15)
    np.testing.assert_allclose(
        np.asarray(jax.jit(jax.vmap(f))(*args)), loop, rtol=1e-14, atol=1e-15
    )
    assert jax.vmap(f)(*args).dtype == jnp.float64
