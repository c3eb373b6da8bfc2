"""The scene's poses computed for all frames at once (arm3dof.viz.scene.poses): the same
numbers, to the bit, as Pinocchio's frame-by-frame conversions."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from arm3dof.viz.scene.poses import _quaternions, _same_hemisphere


def test_quaternions_are_pinocchios_to_the_bit():
    rng = np.random.default_rng(3)
    rots = [pin.exp3(rng.normal(size=3) * 2.0) for _ in range(4000)]
    # every branch of the conversion: trace > 0 and each of the three largest diagonals
    rots += [pin.exp3(np.array(v) * np.pi) for v in np.eye(3)]
    rots += [np.eye(3), np.diag([1.0, -1.0, -1.0]), np.diag([-1.0, 1.0, -1.0]),
             np.diag([-1.0, -1.0, 1.0])]
    stack = np.array(rots).reshape(-1, 1, 3, 3)
    got = _quaternions(stack)[:, 0]
    want = np.array([pin.Quaternion(r).coeffs() for r in rots])
    assert np.array_equal(got, want)


def _loop(quat: np.ndarray) -> np.ndarray:
    q = quat.copy()
    for k in range(1, q.shape[0]):
        flip = np.sum(q[k] * q[k - 1], axis=1) < 0
        q[k, flip] *= -1.0
    return q


def test_hemisphere_flips_are_the_frame_by_frame_ones():
    rng = np.random.default_rng(4)
    quat = rng.normal(size=(300, 3, 4))
    quat /= np.linalg.norm(quat, axis=2, keepdims=True)
    want = _loop(quat)
    _same_hemisphere(quat)
    assert np.array_equal(quat, want)
    # a product of exactly zero (orthogonal neighbours): the frame-by-frame rule
    zero = np.array([[[1.0, 0, 0, 0]], [[0, 1.0, 0, 0]], [[0, -1.0, 0, 0]], [[0, 0.5, 0, 0]]])
    want = _loop(zero)
    _same_hemisphere(zero)
    assert np.array_equal(zero, want)
