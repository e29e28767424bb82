"""Spatial algebra (Featherstone), the few pieces the shock formula needs.

Conventions, stated once: a spatial motion vector is ``[ω; v]`` where ``v`` is the velocity of the
body-fixed point at the world origin (Plücker coordinates, one world frame fixed at the impact
instant); a spatial force is ``[n; f]`` with ``n`` the moment about the origin.  All 3-vectors are
(3, 1) columns.  Every function works on numpy values and CasADi SX/MX alike (see ``legopt.core.ops``).
"""
from __future__ import annotations

from legopt.core import ops
from legopt.core.ops import Array


def skew(p: Array) -> Array:
    """The cross-product matrix: ``skew(p) @ x == p × x``."""
    p = ops.column(p)
    return ops.block([[0.0, -p[2, 0], p[1, 0]],
                      [p[2, 0], 0.0, -p[0, 0]],
                      [-p[1, 0], p[0, 0], 0.0]])


def mcI(m: object, c: Array, Ic: Array) -> Array:
    """Spatial inertia of a body of mass ``m``, centre of mass ``c`` and rotational inertia ``Ic``
    about its centre of mass (world axes), expressed at the world origin (spatial_v2 ``mcI``)."""
    C = skew(c)
    Ic = ops.matrix(Ic)
    return ops.block([[Ic + m * (C @ C.T), m * C],
                      [m * C.T, m * ops.eye(3)]])


def point_map(p: Array) -> Array:
    """Eq. (9): the 3×6 matrix taking a spatial velocity to the linear velocity of the body-fixed
    point at ``p``; its transpose takes a force through ``p`` to a spatial force."""
    return ops.block([[skew(p).T, ops.eye(3)]])


def revolute_axis(u: Array, c: Array) -> Array:
    """The motion subspace ``s`` of a revolute joint turning about unit axis ``u`` through point ``c``:
    ``[u; c × u]`` (the velocity at the origin of a unit rotation about that line)."""
    u, c = ops.column(u), ops.column(c)
    return ops.block([[u], [skew(c) @ u]])


def motion_transform(E: Array, t: Array) -> Array:
    """Plücker transform of motion vectors into a world frame in which a point ``p`` has coordinates
    ``E p + t``: ``[ω'; v'] = X [ω; v]``.  Force vectors transform by ``X⁻ᵀ``."""
    E = ops.matrix(E)
    return ops.block([[E, ops.zeros(3, 3)], [skew(t) @ E, E]])
