"""Coordinates of multi-dof tree joints: balls (spherical) and free bodies (free-flyer), batched over samples.

The engine works in joint coordinates x (N, nv). A one-dof joint's coordinate is its value; a ball's three
coordinates are the rotation vector theta of its rotation (R = exp(theta)); a free body's six are its
origin's world position p [m] (Pinocchio's q[0:3]) and the rotation vector of its orientation. Pinocchio's
velocity of these joints is local (right-trivialized): R' = R [omega]x, p' = R v_lin. So:

* :func:`quaternion_of` / :func:`rotation_vector_of` convert theta to and from Pinocchio's quaternion
  [x, y, z, w];
* :func:`retract_rotation` moves theta by a local step: exp(theta_new) = exp(theta) exp(d omega) (Newton's
  steps are in the velocity space, the Jacobians' own);
* :func:`rotation_rate` is theta' = Jr^-1(theta) omega, the rate of the coordinates for a local angular
  velocity (predictions along a motion extrapolate x with it).

Rotation vectors are kept with |theta| <= pi.
"""

from __future__ import annotations

import numpy as np


def quaternion_of(theta: np.ndarray) -> np.ndarray:
    """Unit quaternions [x, y, z, w] (..., 4) of rotation vectors theta (..., 3)."""
    angle = np.linalg.norm(theta, axis=-1)
    half = 0.5 * angle
    small = angle < 1e-8
    k = np.where(small, 0.5 - angle**2 / 48.0, np.sin(half) / np.where(small, 1.0, angle))
    return np.concatenate([theta * k[..., None], np.cos(half)[..., None]], axis=-1)


def rotation_vector_of(quat: np.ndarray) -> np.ndarray:
    """Rotation vectors theta (..., 3), |theta| <= pi, of quaternions [x, y, z, w] (..., 4) (any norm)."""
    q = quat / np.linalg.norm(quat, axis=-1, keepdims=True)
    q = np.where(q[..., 3:] < 0.0, -q, q)
    v, w = q[..., :3], q[..., 3]
    s = np.linalg.norm(v, axis=-1)
    angle = 2.0 * np.arctan2(s, w)
    small = s < 1e-8
    k = np.where(small, 2.0 / np.where(w > 0.0, w, 1.0) * (1.0 + s**2 / 3.0), angle / np.where(small, 1.0, s))
    return v * k[..., None]


def quaternion_product(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a b of quaternions [x, y, z, w] (..., 4)."""
    av, aw = a[..., :3], a[..., 3:]
    bv, bw = b[..., :3], b[..., 3:]
    v = aw * bv + bw * av + np.cross(av, bv)
    w = aw * bw - np.sum(av * bv, axis=-1, keepdims=True)
    return np.concatenate([v, w], axis=-1)


def rotation_matrix_of(theta: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of rotation vectors theta (..., 3) (Rodrigues)."""
    angle = np.linalg.norm(theta, axis=-1)
    small = angle < 1e-8
    a = np.where(small, 1.0 - angle**2 / 6.0, np.sin(angle) / np.where(small, 1.0, angle))
    b = np.where(small, 0.5 - angle**2 / 24.0, (1.0 - np.cos(angle)) / np.where(small, 1.0, angle**2))
    K = np.zeros((*theta.shape[:-1], 3, 3))
    K[..., 0, 1], K[..., 0, 2] = -theta[..., 2], theta[..., 1]
    K[..., 1, 0], K[..., 1, 2] = theta[..., 2], -theta[..., 0]
    K[..., 2, 0], K[..., 2, 1] = -theta[..., 1], theta[..., 0]
    return np.eye(3) + a[..., None, None] * K + b[..., None, None] * (K @ K)


def retract_rotation(theta: np.ndarray, domega: np.ndarray) -> np.ndarray:
    """theta_new (..., 3) with exp(theta_new) = exp(theta) exp(domega): a local step domega (..., 3)."""
    return rotation_vector_of(quaternion_product(quaternion_of(theta), quaternion_of(domega)))


def rotation_rate(theta: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """theta' = Jr^-1(theta) omega (..., 3): the rate of the rotation vector for the local angular velocity
    omega, Jr^-1 = I + [theta]x / 2 + c [theta]x^2 with c = 1 / a^2 - (1 + cos a) / (2 a sin a), a = |theta|."""
    angle = np.linalg.norm(theta, axis=-1)
    small = angle < 1e-4
    safe = np.where(small, 1.0, angle)
    c = np.where(
        small, 1.0 / 12.0 + angle**2 / 720.0, 1.0 / safe**2 - (1.0 + np.cos(safe)) / (2.0 * safe * np.sin(safe))
    )
    t_w = np.cross(theta, omega)
    return omega + 0.5 * t_w + c[..., None] * np.cross(theta, t_w)


__all__ = [
    "quaternion_of",
    "quaternion_product",
    "retract_rotation",
    "rotation_matrix_of",
    "rotation_rate",
    "rotation_vector_of",
]
