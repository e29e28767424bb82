"""The independent route to R through Pinocchio, for URDF legs: the whole robot in joint space.

R = J_Q H⁻¹ J_Pᵀ (J_P H⁻¹ J_Pᵀ)⁻¹ with H from Pinocchio's ``crba`` (plus each rotor's kinetic energy
from Pinocchio's joint Jacobians), J_P and J_Q from its frame Jacobians, and the stance feet's
contacts through a null-space basis.  It uses legopt's URDF parse only to find the robot, chain and
frames; none of ``legopt.core.shock``.
"""
from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from legopt.checks.jointspace import null_space_qr
from legopt.legs.urdf import Robot, UrdfTemplate


def pinocchio_shock_matrix(robot: Robot | UrdfTemplate, angles: Mapping[str, float], *, mass_scale: Mapping[str, float] | None = None,
                           rotors: Mapping[str, tuple[float, float]] | None = None,
                           point_masses: Mapping[str, list[tuple[float, np.ndarray]]] | None = None,
                           rig: np.ndarray | None = None) -> np.ndarray:
    """The independent route through Pinocchio: R = J_Q H⁻¹ J_Pᵀ (J_P H⁻¹ J_Pᵀ)⁻¹ on the whole robot,
    H from ``crba`` (plus each rotor's own kinetic energy from Pinocchio's joint Jacobians), J_P, J_Q
    from frame Jacobians, and the stance feet's constraints through the null space of their Jacobians.
    ``robot`` is a URDF leg's template (``problem.template``) or its parsed robot.  Design changes are applied to a copy of the Pinocchio model: ``mass_scale`` by link, ``rotors``
    by joint name (inertia, gear), ``point_masses`` by link (mass, position in the world frame); ``rig``
    (6×d, [ω; v] in the base frame) confines the base's velocity to its span, as a test rig does."""
    if isinstance(robot, UrdfTemplate):
        robot = robot.robot
    pin, m0 = robot.pin, robot.model
    m = m0.copy() if hasattr(m0, "copy") else pin.Model(m0)
    q = robot.q(angles)
    d = m.createData()
    pin.forwardKinematics(m, d, q)
    for j, link in zip(robot.chain, robot.links):
        I = m.inertias[j]
        s = (mass_scale or {}).get(link, 1.0)
        I = pin.Inertia(s * I.mass, I.lever, s * I.inertia)
        for mass, x in (point_masses or {}).get(link, []):
            local = d.oMi[j].actInv(np.asarray(x, float))
            I = I + pin.Inertia(mass, local, np.zeros((3, 3)))
        m.inertias[j] = I
    d = m.createData()
    H = np.array(pin.crba(m, d, q))
    H = np.triu(H) + np.triu(H, 1).T
    pin.forwardKinematics(m, d, q)
    pin.updateFramePlacements(m, d)
    pin.computeJointJacobians(m, d, q)
    for name, (Jr, n) in (rotors or {}).items():
        j = m.getJointId(name)
        parent = m.parents[j]
        u = np.array(d.oMi[j].rotation) @ np.array(d.joints[j].S).ravel()[3:6]
        Jw = np.array(pin.getJointJacobian(m, d, parent, pin.LOCAL_WORLD_ALIGNED))[3:6] if parent > 0 else np.zeros((3, m.nv))
        row = u @ Jw
        row[m.joints[j].idx_v] += n                # the rotor spins at u·ω_parent + n q̇ about its axis
        H += Jr * np.outer(row, row)
    JP = np.array(pin.getFrameJacobian(m, d, robot.frame_id(robot.spec.foot, "foot"), pin.LOCAL_WORLD_ALIGNED))[0:3]
    Jb = np.array(pin.getJointJacobian(m, d, 1, pin.LOCAL_WORLD_ALIGNED))
    Qw = np.array(d.oMi[1].act(np.array(robot.spec.Q, float)))
    r = Qw - np.array(d.oMi[1].translation)
    JQ = Jb[0:3] + np.cross(Jb[3:6].T, r).T       # v_Q = v_base + ω × (Q − base origin)
    K = [np.array(pin.getFrameJacobian(m, d, f, pin.LOCAL_WORLD_ALIGNED))[0:3] for f in robot.stance]
    if rig is not None:                          # the base's [ω; v] may only lie in span(rig)
        T = np.asarray(rig, float).reshape(6, -1)
        C = np.linalg.svd(np.hstack([T, np.zeros((6, 6 - T.shape[1]))]))[0][:, T.shape[1]:] if T.shape[1] else np.eye(6)
        K.append(C.T @ np.vstack([Jb[3:6], Jb[0:3]]))
    G = null_space_qr(np.vstack(K)) if K else np.eye(m.nv)
    Hg, JPg, JQg = G.T @ H @ G, JP @ G, JQ @ G
    X = np.linalg.solve(Hg, JPg.T)
    return JQg @ X @ np.linalg.inv(JPg @ X)
