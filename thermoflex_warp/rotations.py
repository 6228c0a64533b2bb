"""Rotations of the hub: the cross-product matrix, quaternions, rotation vectors.

Conventions: a quaternion is ``[x, y, z, w]`` (scalar last); ``quat_to_matrix(q)`` maps hub
axes to inertial axes, ``v_I = A(q) v_hub``.  Imports nothing of the project.
"""
import numpy as np


def skew(v):
    """The cross-product matrix: ``skew(v) @ u == np.cross(v, u)``."""
    x, y, z = v
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def skew_square(v):
    """skew(v)^2 = v v^T - |v|^2 I (``skew_square(w) @ u == w x (w x u)``: the centrifugal tensor)."""
    return np.outer(v, v) - (v @ v) * np.eye(3)


def quat_to_matrix(q):
    x, y, z, w = np.asarray(q, dtype=float) / np.linalg.norm(q)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def matrix_to_quat(A):
    """Quaternion [x, y, z, w] (w >= 0) of a rotation matrix (Shepperd's method)."""
    A = np.asarray(A, dtype=float)
    tr = np.trace(A)
    cands = [tr, A[0, 0], A[1, 1], A[2, 2]]
    i = int(np.argmax(cands))
    if i == 0:
        w = 0.5 * np.sqrt(1.0 + tr)
        q = np.array([(A[2, 1] - A[1, 2]) / (4 * w), (A[0, 2] - A[2, 0]) / (4 * w), (A[1, 0] - A[0, 1]) / (4 * w), w])
    elif i == 1:
        x = 0.5 * np.sqrt(1.0 + 2 * A[0, 0] - tr)
        q = np.array([x, (A[0, 1] + A[1, 0]) / (4 * x), (A[0, 2] + A[2, 0]) / (4 * x), (A[2, 1] - A[1, 2]) / (4 * x)])
    elif i == 2:
        y = 0.5 * np.sqrt(1.0 + 2 * A[1, 1] - tr)
        q = np.array([(A[0, 1] + A[1, 0]) / (4 * y), y, (A[1, 2] + A[2, 1]) / (4 * y), (A[0, 2] - A[2, 0]) / (4 * y)])
    else:
        z = 0.5 * np.sqrt(1.0 + 2 * A[2, 2] - tr)
        q = np.array([(A[0, 2] + A[2, 0]) / (4 * z), (A[1, 2] + A[2, 1]) / (4 * z), z, (A[1, 0] - A[0, 1]) / (4 * z)])
    q /= np.linalg.norm(q)
    return q if q[3] >= 0 else -q


def rotvec_to_matrix(phi):
    """exp(skew(phi)) by Rodrigues' formula."""
    phi = np.asarray(phi, dtype=float)
    th = np.linalg.norm(phi)
    K = skew(phi)
    if th < 1e-8:
        return np.eye(3) + K + 0.5 * K @ K
    return np.eye(3) + (np.sin(th) / th) * K + ((1 - np.cos(th)) / th ** 2) * K @ K


def matrix_to_rotvec(A):
    """log of a rotation matrix as a rotation vector (|phi| <= pi)."""
    q = matrix_to_quat(A)
    s = np.linalg.norm(q[:3])
    if s < 1e-12:
        return 2.0 * q[:3]
    return 2.0 * np.arctan2(s, q[3]) * q[:3] / s


def rotation_angle_deg(A_ref, A):
    """Angle [deg] of the rotation taking A_ref to A."""
    q = matrix_to_quat(np.asarray(A_ref).T @ np.asarray(A))
    return float(np.degrees(2.0 * np.arctan2(np.linalg.norm(q[:3]), abs(q[3]))))
