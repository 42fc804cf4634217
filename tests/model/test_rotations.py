"""The rotations home (reachbot.model.rotations) against scipy.spatial.transform.Rotation, the
independent oracle, and the identities of rotations: round trips, orthonormality and determinant,
the double cover, small angles and half turns; and the compiled twins of
reachbot.model.spatial against it."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation, Slerp

from reachbot.model import rotations as rot
from reachbot.model import spatial as S

N = 500


def _quats(rng, n=N) -> np.ndarray:
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def _scipy_quat(q) -> np.ndarray:
    """Ours (w, x, y, z) as scipy's (x, y, z, w)."""
    return np.roll(np.asarray(q, float), -1, axis=-1)


def _ours(q_xyzw) -> np.ndarray:
    return np.roll(np.asarray(q_xyzw, float), 1, axis=-1)


def _special_vectors(rng) -> np.ndarray:
    """Rotation vectors at the edges: zero, tiny, half turns about axes and random directions,
    just below a half turn."""
    axes = np.vstack([np.eye(3), -np.eye(3), rng.normal(size=(10, 3))])
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    angles = [0.0, 1e-300, 1e-12, 1e-8, 1e-4, math.pi - 1e-9, math.pi]
    return np.array([a * n for n in axes for a in angles])


def test_quat_to_matrix_is_scipys_matrix_for_q_and_minus_q():
    q = _quats(np.random.default_rng(0))
    R = rot.quat_to_matrix(q)
    oracle = Rotation.from_quat(_scipy_quat(q)).as_matrix()
    np.testing.assert_allclose(R, oracle, atol=1e-14)
    np.testing.assert_allclose(rot.quat_to_matrix(-q), R, atol=1e-15)          # double cover
    np.testing.assert_allclose(rot.quat_to_matrix(3.7 * q), R, atol=1e-14)     # any norm
    np.testing.assert_allclose(R @ np.swapaxes(R, -1, -2), np.broadcast_to(np.eye(3), R.shape),
                               atol=1e-14)
    np.testing.assert_allclose(np.linalg.det(R), 1.0, atol=1e-13)
    # body to world, active: a quarter turn about z takes body x to world y
    qz = [math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)]
    np.testing.assert_allclose(rot.quat_to_matrix(qz) @ [1.0, 0.0, 0.0], [0, 1, 0], atol=1e-15)


def test_leading_axes_are_broadcast():
    q = _quats(np.random.default_rng(1), 24).reshape(2, 3, 4, 4)
    R = rot.quat_to_matrix(q)
    assert R.shape == (2, 3, 4, 3, 3)
    np.testing.assert_allclose(R[1, 2, 3], rot.quat_to_matrix(q[1, 2, 3]), atol=0)
    assert rot.matrix_to_quat(R).shape == q.shape
    assert rot.quat_to_rotvec(q).shape == (2, 3, 4, 3)
    assert rot.quat_slerp(q, q[::-1], 0.3).shape == q.shape
    assert np.shape(rot.quat_angle(q, q[0, 0, 0])) == (2, 3, 4)


def test_matrix_to_quat_inverts_on_every_branch_of_shepperds_method():
    rng = np.random.default_rng(2)
    q = np.vstack([_quats(rng), rot.rotvec_to_quat(_special_vectors(rng))])
    R = rot.quat_to_matrix(q)
    back = rot.matrix_to_quat(R)
    assert np.all(back[:, 0] >= 0.0)
    np.testing.assert_allclose(np.linalg.norm(back, axis=1), 1.0, atol=1e-15)
    # the same rotation: q or -q
    np.testing.assert_allclose(np.abs(np.sum(back * q, axis=1)), 1.0, atol=1e-12)
    np.testing.assert_allclose(rot.quat_to_matrix(back), R, atol=1e-12)
    np.testing.assert_allclose(R, Rotation.from_quat(_scipy_quat(back)).as_matrix(), atol=1e-12)
    tr = np.trace(R, axis1=1, axis2=2)
    branch = np.argmax(np.column_stack([tr, R[:, 0, 0], R[:, 1, 1], R[:, 2, 2]]), axis=1)
    assert set(branch.tolist()) == {0, 1, 2, 3}


@pytest.mark.parametrize("which", ["random", "special"])
def test_rotation_vectors_agree_with_scipy_and_round_trip(which):
    rng = np.random.default_rng(3)
    if which == "random":
        r = rng.normal(size=(N, 3))
        r *= (rng.uniform(0, math.pi, N) / np.linalg.norm(r, axis=1))[:, None]
    else:
        r = _special_vectors(rng)
    oracle = Rotation.from_rotvec(r)
    q = rot.rotvec_to_quat(r)
    np.testing.assert_allclose(rot.quat_to_matrix(q), oracle.as_matrix(), atol=1e-14)
    np.testing.assert_allclose(rot.rotvec_to_matrix(r), oracle.as_matrix(), atol=1e-14)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-15)
    # back: the same vector, except at a half turn, where r and -r are the same rotation
    back = rot.quat_to_rotvec(q)
    half = np.linalg.norm(r, axis=1) > math.pi - 1e-6
    np.testing.assert_allclose(back[~half], r[~half], atol=1e-14, rtol=1e-12)
    np.testing.assert_allclose(np.abs(back[half]), np.abs(r[half]), atol=1e-7)
    np.testing.assert_allclose(rot.quat_to_rotvec(-q), back, atol=1e-15)       # double cover
    via_matrix = rot.matrix_to_rotvec(oracle.as_matrix())
    np.testing.assert_allclose(rot.rotvec_to_matrix(via_matrix), oracle.as_matrix(), atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(via_matrix, axis=1),
                               np.linalg.norm(oracle.as_rotvec(), axis=1), atol=1e-8)


def test_small_angles_keep_their_relative_precision():
    """At 1e-10 rad a rotation vector is 2 v / w to first order: the acos of the trace would
    lose it entirely, the atan2 form keeps every digit."""
    n = np.array([0.6, 0.0, 0.8])
    for angle in (1e-10, 1e-14, 1e-200):
        q = np.concatenate([[math.cos(angle / 2)], math.sin(angle / 2) * n])
        np.testing.assert_allclose(rot.quat_to_rotvec(q), angle * n, rtol=1e-12, atol=0)
        np.testing.assert_allclose(rot.rotvec_to_quat(angle * n), q, rtol=1e-15, atol=0)
    np.testing.assert_array_equal(rot.quat_to_rotvec([1.0, 0.0, 0.0, 0.0]), 0.0)
    np.testing.assert_array_equal(rot.rotvec_to_quat([0.0, 0.0, 0.0]), [1.0, 0.0, 0.0, 0.0])


def test_hamilton_product_composes_matrices_and_conjugate_inverts():
    rng = np.random.default_rng(4)
    a, b = _quats(rng), _quats(rng)
    ab = rot.quat_multiply(a, b)
    np.testing.assert_allclose(rot.quat_to_matrix(ab),
                               rot.quat_to_matrix(a) @ rot.quat_to_matrix(b), atol=1e-14)
    oracle = Rotation.from_quat(_scipy_quat(a)) * Rotation.from_quat(_scipy_quat(b))
    np.testing.assert_allclose(rot.quat_to_matrix(ab), oracle.as_matrix(), atol=1e-14)
    ident = rot.quat_multiply(a, rot.quat_conjugate(a))
    np.testing.assert_allclose(ident, np.tile([1.0, 0, 0, 0], (N, 1)), atol=1e-15)


def test_angle_between_attitudes_is_scipys_magnitude():
    rng = np.random.default_rng(5)
    q0, q1 = _quats(rng), _quats(rng)
    q1[::2] *= -1.0                             # the double cover must not change the angle
    rel = Rotation.from_quat(_scipy_quat(q0)).inv() * Rotation.from_quat(_scipy_quat(q1))
    np.testing.assert_allclose(rot.quat_angle(q0, q1), rel.magnitude(), atol=1e-12)
    assert rot.quat_angle(q0[0], -q0[0]) == pytest.approx(0.0, abs=1e-7)
    # a half turn, and (at the documented accuracy of acos near 1) a small one
    r = np.array([0.0, math.pi, 0.0])
    assert rot.quat_angle([1.0, 0, 0, 0], rot.rotvec_to_quat(r)) == pytest.approx(math.pi,
                                                                                abs=1e-15)
    small = rot.rotvec_to_quat([1e-5, 0.0, 0.0])
    assert rot.quat_angle([1.0, 0, 0, 0], small) == pytest.approx(1e-5, abs=3e-8)
    assert isinstance(rot.quat_angle(q0[0], q1[0]), float)


def test_slerp_is_scipys_slerp_along_the_shorter_arc():
    rng = np.random.default_rng(6)
    q0, q1 = _quats(rng, 200), _quats(rng, 200)
    s = rng.uniform(0, 1, 200)
    ours = rot.quat_slerp(q0, q1, s)
    for k in range(200):
        a, b = q0[k], q1[k] if q0[k] @ q1[k] >= 0 else -q1[k]    # scipy's slerp is not shortest
        ref = Slerp([0.0, 1.0], Rotation.from_quat(_scipy_quat(np.array([a, b]))))(s[k])
        np.testing.assert_allclose(rot.quat_to_matrix(ours[k]), ref.as_matrix(), atol=1e-12)
    np.testing.assert_allclose(np.linalg.norm(ours, axis=1), 1.0, atol=1e-15)
    np.testing.assert_allclose(rot.quat_slerp(q0, q1, 0.0), q0, atol=1e-14)
    end = rot.quat_slerp(q0, q1, 1.0)
    np.testing.assert_allclose(rot.quat_to_matrix(end), rot.quat_to_matrix(q1), atol=1e-12)
    # the angle from q0 grows in proportion to s
    np.testing.assert_allclose(rot.quat_angle(q0, ours), s * rot.quat_angle(q0, q1), atol=1e-7)
    # the same attitude (within 1e-12): linear, and unit
    np.testing.assert_allclose(rot.quat_slerp(q0[0], -q0[0], 0.5), q0[0], atol=1e-15)


def test_compiled_twins_agree_with_the_numpy_home():
    """reachbot.model.spatial keeps numba-compiled twins (one quaternion, into a caller's array,
    inlined into the loop): its matrix and its attitude error agree with this module."""
    rng = np.random.default_rng(7)
    q, qd = _quats(rng, 200), _quats(rng, 200)
    out = np.empty((3, 3))
    for k in range(200):
        S.quat_to_matrix(3.0 * q[k], out)
        np.testing.assert_allclose(out, rot.quat_to_matrix(q[k]), atol=1e-15)
        e = np.array(S.attitude_error(q[k], qd[k]))
        # the error of R R_d^T, a rotation vector in C_w
        ref = rot.quat_to_rotvec(rot.quat_multiply(q[k], rot.quat_conjugate(qd[k])))
        np.testing.assert_allclose(e, ref, atol=1e-12)
