"""Mechanism-independent kinematic data and helpers.

A mechanism's kinematics produce a :class:`BodyMotion` (every body's frame pose, twist and
acceleration for N samples); the reaction solver needs nothing else from the mechanism.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["BodyMotion", "cross", "direction_angles", "dot", "rot_x", "rot_y", "universal_rotation"]


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product over the last axis (cheaper than np.cross for small stacks)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack((a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0), axis=-1)


def dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Dot product over the last axis."""
    return np.einsum("...i,...i->...", a, b)


def rot_x(a: np.ndarray) -> np.ndarray:
    """Rotations about x by angles ``a`` (N,) [rad] -> (N, 3, 3)."""
    c, s = np.cos(a), np.sin(a)
    R = np.zeros((*np.shape(a), 3, 3))
    R[..., 0, 0] = 1.0
    R[..., 1, 1], R[..., 1, 2] = c, -s
    R[..., 2, 1], R[..., 2, 2] = s, c
    return R


def rot_y(b: np.ndarray) -> np.ndarray:
    """Rotations about y by angles ``b`` (N,) [rad] -> (N, 3, 3)."""
    c, s = np.cos(b), np.sin(b)
    R = np.zeros((*np.shape(b), 3, 3))
    R[..., 1, 1] = 1.0
    R[..., 0, 0], R[..., 0, 2] = c, s
    R[..., 2, 0], R[..., 2, 2] = -s, c
    return R


@dataclass(frozen=True)
class BodyMotion:
    """Pose, twist and acceleration of every body's frame origin, for N samples.

    Attributes (all base frame)
    ---------------------------
    R : ndarray (N, nb, 3, 3)
        Body-frame orientation (columns are the body axes).
    r, v, a : ndarray (N, nb, 3)
        Position [m], velocity [m/s] and acceleration [m/s²] of the body-frame origin.
    w, wd : ndarray (N, nb, 3)
        Angular velocity [rad/s] and angular acceleration [rad/s²].
    """

    R: np.ndarray
    r: np.ndarray
    v: np.ndarray
    a: np.ndarray
    w: np.ndarray
    wd: np.ndarray

    def point(self, body: int, local: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity, acceleration (N, 3) of a point fixed in ``body`` [m, m/s, m/s²]."""
        rho = self.R[:, body] @ np.asarray(local, float)
        w, wd = self.w[:, body], self.wd[:, body]
        vel = self.v[:, body] + cross(w, rho)
        acc = self.a[:, body] + cross(wd, rho) + cross(w, cross(w, rho))
        return self.r[:, body] + rho, vel, acc


def universal_rotation(F0, a, ad, add, b, bd, bdd):
    """Orientation and rates of a body on a universal joint, R = F0 Rx(a) Ry(b).

    Parameters
    ----------
    F0 : ndarray (3, 3) or (N, 3, 3)
        Reference frame of the joint in the base frame; its x axis is the first (fixed) axis.
    a, ad, add, b, bd, bdd : ndarray (N,)
        The two joint angles [rad] and their first and second time derivatives.

    Returns
    -------
    R : (N, 3, 3); w, wd : (N, 3) angular velocity and acceleration [rad/s, rad/s²];
    u1, u2 : (N, 3) the first and second joint axes in the base frame.
    """
    Rxa = F0 @ rot_x(a)
    R = Rxa @ rot_y(b)
    u1 = np.broadcast_to(np.asarray(F0)[..., :, 0], Rxa[..., :, 0].shape)
    u2 = Rxa[..., :, 1]
    w = ad[..., None] * u1 + bd[..., None] * u2
    wd = add[..., None] * u1 + bdd[..., None] * u2 + (ad * bd)[..., None] * cross(u1, u2)
    return R, w, wd, u1, u2


def direction_angles(F0, d, dd, ddd):
    """Universal-joint angles pointing the local z axis along a vector, with their derivatives.

    Solves F0 Rx(a) Ry(b) e_z = d / |d| for (a, b), i.e. the angles of a universal joint whose
    first axis is F0's x axis and whose carried body has its z axis along ``d``.

    Parameters
    ----------
    F0 : ndarray (3, 3) or (N, 3, 3)
    d, dd, ddd : ndarray (N, 3)
        The vector [m] and its first and second time derivatives.

    Returns
    -------
    dict with length ``l, ld, ldd`` (N,), unit vector ``e, ed, edd`` (N, 3), and the angles
    ``a, ad, add, b, bd, bdd`` (N,) [rad, rad/s, rad/s²].
    """
    l = np.sqrt(dot(d, d))
    e = d / l[:, None]
    ld = dot(e, dd)
    ed = (dd - ld[:, None] * e) / l[:, None]
    ldd = dot(e, ddd) + l * dot(ed, ed)
    edd = (ddd - ldd[:, None] * e - 2.0 * ld[:, None] * ed) / l[:, None]
    FT = np.swapaxes(np.asarray(F0), -1, -2)
    x, y, z = np.moveaxis(np.einsum("...ij,...j->...i", FT, e), -1, 0)
    xd, yd, zd = np.moveaxis(np.einsum("...ij,...j->...i", FT, ed), -1, 0)
    xdd, ydd, zdd = np.moveaxis(np.einsum("...ij,...j->...i", FT, edd), -1, 0)
    b = np.arcsin(np.clip(x, -1.0, 1.0))
    cb = np.cos(b)
    bd = xd / cb
    bdd = (xdd + np.sin(b) * bd**2) / cb
    Y, Yd, Ydd = -y, -yd, -ydd
    a = np.arctan2(Y, z)
    den = Y**2 + z**2
    num = z * Yd - Y * zd
    ad = num / den
    add = ((z * Ydd - Y * zdd) * den - num * 2.0 * (Y * Yd + z * zd)) / den**2
    return {
        "l": l,
        "ld": ld,
        "ldd": ldd,
        "e": e,
        "ed": ed,
        "edd": edd,
        "a": a,
        "ad": ad,
        "add": add,
        "b": b,
        "bd": bd,
        "bdd": bdd,
    }
