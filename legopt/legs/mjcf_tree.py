"""An MJCF's compiled tree, as ``legopt.legs.mjcf`` reads it: MuJoCo's model checked for what legopt
can represent, its equalities sorted, a rotor body's inertia with its free joints reduced out, and a
Pinocchio model of the same tree (bodies, hinges, inertias, sites and armature) for
``legopt.legs.urdf.Robot``.

MuJoCo's conventions, stated once: a body's ``pos``/``quat`` are relative to its parent's frame at
``qpos0``; a hinge turns the body about ``jnt_axis`` through ``jnt_pos``, both in the body's frame,
the joints of one body applied in order; ``qpos0`` of a hinge (its ``ref``) is the angle the file's
pose is written at.  The Pinocchio model puts each hinge's frame at its anchor with the body's
orientation, so that its angle is qpos − qpos0, and the root's free joint at the world origin (the
base frame is the world frame at impact, as for a URDF leg).
"""
from __future__ import annotations

import hashlib
from dataclasses import dataclass
from xml.etree import ElementTree
from pathlib import Path

import numpy as np

from legopt.errors import LegError

MASS_TOL = 1e-12         # a reduced rotor mass below this × the body's is zero


def mujoco_module():
    try:
        import mujoco
    except ImportError:
        raise LegError("MJCF legs need MuJoCo: pip install 'legopt[sim]'") from None
    return mujoco


def _skew(p: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -p[2], p[1]], [p[2], 0.0, -p[0]], [-p[1], p[0], 0.0]])


class MjcfTree:
    """A compiled MJCF checked for what legopt can represent: one free root body whose tree holds
    every moving body, and no flex; ``data`` is its kinematics at ``qpos0``."""

    def __init__(self, path: Path) -> None:
        self.mj = mj = mujoco_module()
        self.path, self.where = path, f"mjcf {path.name}"
        try:
            self.model = m = mj.MjModel.from_xml_path(str(path))
        except ValueError as err:
            said = " ".join(str(err).split())
            raise LegError(f"{self.where}: MuJoCo could not compile it: {said[:300]}") from None
        self.data = mj.MjData(m)
        mj.mj_kinematics(m, self.data)
        free = [j for j in range(m.njnt) if m.jnt_type[j] == mj.mjtJoint.mjJNT_FREE]
        roots = [b for b in range(1, m.nbody) if m.body_parentid[b] == 0 and m.body_jntnum[b] > 0]
        if not free or len(roots) != 1 or m.jnt_bodyid[free[0]] != roots[0] or m.body_jntnum[roots[0]] != 1:
            raise LegError(f"{self.where}: has no free root body: legopt takes the body under the worldbody whose only joint "
                           "is a <freejoint/> as the torso (the rest of the robot is folded into it)")
        self.root = int(roots[0])
        if len(free) > 1:
            raise LegError(f"{self.where}: body {self.body_name(int(m.jnt_bodyid[free[1]]))!r} has a second free joint; "
                           "legopt models one robot, free at its root")
        stray = [j for j in range(m.njnt) if m.body_rootid[m.jnt_bodyid[j]] != self.root]
        if stray:
            raise LegError(f"{self.where}: joint {self.joint_name(stray[0])!r} moves a body outside the free root's tree")
        if getattr(m, "nflex", 0):
            raise LegError(f"{self.where}: has {m.nflex} flex (deformable) object(s), which legopt cannot model")

    def digest(self) -> str:
        """What the robot's files say, hashed: the MJCF's text and the text of every file it includes
        (``<include file>``, each by its name as written, in order, recursively), so an edit in an
        included file makes another robot (the main file's bytes alone missed it), while a copy of
        the folder elsewhere, or another MuJoCo version, is the same robot.  Meshes are not read
        (the robot's inertias come from what the files say of them)."""
        h = hashlib.sha256()
        seen: set[Path] = set()

        def add(path: Path, name: str) -> None:
            path = path.resolve()
            if path in seen or not path.is_file():
                return
            seen.add(path)
            data = path.read_bytes()
            for part in (name.encode(), len(data).to_bytes(8, "little"), data):
                h.update(part)
            try:
                root = ElementTree.fromstring(data)
            except ElementTree.ParseError:
                return
            for inc in root.iter("include"):
                f = inc.get("file")
                if f:                 # MuJoCo reads it from the main file's folder (else the including one's)
                    found = self.path.parent / f
                    add(found if found.is_file() else path.parent / f, f)
        add(self.path, "")               # the main file by its text alone: a renamed copy is the same robot
        return "mjcf:" + h.hexdigest()

    # -- names -------------------------------------------------------------------------------------
    def _named(self, kind, i: int, fallback: str) -> str:
        name = self.mj.mj_id2name(self.model, kind, i)
        return name if name else fallback

    def body_name(self, b: int) -> str:
        return "world" if b == 0 else self._named(self.mj.mjtObj.mjOBJ_BODY, b, f"body{b}")

    def joint_name(self, j: int) -> str:
        return self._named(self.mj.mjtObj.mjOBJ_JOINT, j, f"joint{j}")

    def site_name(self, s: int) -> str:
        return self._named(self.mj.mjtObj.mjOBJ_SITE, s, f"site{s}")

    def tendon_name(self, t: int) -> str:
        return self._named(self.mj.mjtObj.mjOBJ_TENDON, t, f"tendon{t}")

    def eq_name(self, e: int) -> str:
        return self._named(self.mj.mjtObj.mjOBJ_EQUALITY, e, f"equality{e}")

    def body_id(self, name: str, what: str) -> int:
        """The body that a site or body of this name is on (a site's name wins)."""
        mj, m = self.mj, self.model
        s = mj.mj_name2id(m, mj.mjtObj.mjOBJ_SITE, name)
        if s >= 0:
            return int(m.site_bodyid[s])
        b = mj.mj_name2id(m, mj.mjtObj.mjOBJ_BODY, name)
        if b > 0:
            return b
        raise LegError(f"{self.where}: {what} {name!r} is neither a site nor a body of it")

    # -- structure -----------------------------------------------------------------------------------
    def children(self, b: int) -> list[int]:
        return [c for c in range(1, self.model.nbody) if self.model.body_parentid[c] == b]

    def joints_of_body(self, b: int) -> list[int]:
        m = self.model
        return list(range(m.body_jntadr[b], m.body_jntadr[b] + m.body_jntnum[b]))

    def leg_bodies(self, names: list[str], what: list[str]) -> set[int]:
        """The bodies from the root to each named site or body, inclusive (the root excluded)."""
        out = set()
        for name, w in zip(names, what):
            b = self.body_id(name, w)
            while b not in (0, self.root):
                out.add(b)
                b = int(self.model.body_parentid[b])
        return out

    def joints_of(self, bodies: set[int]) -> list[int]:
        return sorted(j for b in bodies for j in self.joints_of_body(b))

    def rotor_hinge(self, j: int) -> bool:
        """A rotor body's hinge: a hinge of a leaf body other than the root."""
        m = self.model
        b = int(m.jnt_bodyid[j])
        return m.jnt_type[j] == self.mj.mjtJoint.mjJNT_HINGE and b != self.root and not self.children(b)

    def path_joints(self, a: int, b: int) -> set[str]:
        """The joints on the paths from bodies a and b to their nearest common ancestor, by name."""
        def up(x: int) -> list[int]:
            out = []
            while x != 0:
                out.append(x)
                x = int(self.model.body_parentid[x])
            return out
        bodies = set(up(a)) ^ set(up(b))
        return {self.joint_name(j) for x in bodies for j in self.joints_of_body(x)}

    def offsets(self) -> dict[str, float]:
        """Each hinge's qpos0 (its ``ref``): the angle at which the file's pose is written."""
        m = self.model
        return {self.joint_name(j): float(m.qpos0[m.jnt_qposadr[j]]) for j in range(m.njnt)
                if m.jnt_type[j] == self.mj.mjtJoint.mjJNT_HINGE}

    # -- equalities ----------------------------------------------------------------------------------
    def equalities(self) -> tuple[list[int], list[int]]:
        """The active equalities: the connects, and the joint and tendon ones (rotors' ties); any
        other kind is refused, as is a tendon that is not a rotor's tie."""
        mj, m = self.mj, self.model
        connects, ties, used = [], [], set()
        kinds = {int(mj.mjtEq.mjEQ_CONNECT): connects, int(mj.mjtEq.mjEQ_JOINT): ties, int(mj.mjtEq.mjEQ_TENDON): ties}
        for e in range(m.neq):
            if not m.eq_active0[e]:
                continue                  # off at qpos0: MuJoCo does not impose it either
            kind = int(m.eq_type[e])
            if kind not in kinds:
                what = mj.mjtEq(kind).name.removeprefix("mjEQ_").lower()
                raise LegError(f"{self.where}: equality {self.eq_name(e)} is a {what} equality, which legopt cannot model "
                               "(it models connects as loops or stance feet, and joint or tendon ties of rotors)")
            kinds[kind].append(e)
            if kind == mj.mjtEq.mjEQ_TENDON:
                used.add(int(m.eq_obj1id[e]))
        for t in range(m.ntendon):
            if t not in used:
                raise LegError(f"{self.where}: tendon {self.tendon_name(t)!r} is not a rotor's tie; legopt cannot model tendons")
        return connects, ties

    def connect(self, e: int) -> tuple[int, np.ndarray, int, np.ndarray]:
        """A connect's two bodies and its point in each body's frame (body 0: the world)."""
        mj, m = self.mj, self.model
        d = np.asarray(m.eq_data[e], float)
        if m.eq_objtype[e] == mj.mjtObj.mjOBJ_SITE:
            s1, s2 = int(m.eq_obj1id[e]), int(m.eq_obj2id[e])
            return int(m.site_bodyid[s1]), np.array(m.site_pos[s1]), int(m.site_bodyid[s2]), np.array(m.site_pos[s2])
        return int(m.eq_obj1id[e]), d[0:3].copy(), max(int(m.eq_obj2id[e]), 0), d[3:6].copy()

    def fixed_tendon(self, t: int, label: str) -> list[tuple[int, float]]:
        """A fixed tendon's (joint, coefficient) pairs; a spatial one, or one with inertia, is refused."""
        mj, m = self.mj, self.model
        adr, num = int(m.tendon_adr[t]), int(m.tendon_num[t])
        if any(m.wrap_type[k] != mj.mjtWrap.mjWRAP_JOINT for k in range(adr, adr + num)):
            raise LegError(f"{self.where}: equality {label} ties tendon {self.tendon_name(t)!r}, a spatial tendon; legopt "
                           "reads only a fixed tendon over joints as a rotor's tie")
        if float(np.asarray(getattr(m, "tendon_armature", np.zeros(m.ntendon)))[t]):
            raise LegError(f"{self.where}: tendon {self.tendon_name(t)!r} has armature, which legopt cannot model")
        return [(int(m.wrap_objid[k]), float(m.wrap_prm[k])) for k in range(adr, adr + num)]

    def tie_rows(self, pm, rotors) -> np.ndarray:
        """Rows T over the Pinocchio model's velocity: T q̇ = 0 for each rotor geared to the rest of
        the robot (q̇_r − Σ c_j q̇_j)."""
        rows = []
        for r in rotors:
            row = np.zeros(pm.nv)
            row[pm.joints[pm.getJointId(self.joint_name(r.hinge))].idx_v] = 1.0
            for j, c in r.rates:
                row[pm.joints[pm.getJointId(self.joint_name(j))].idx_v] -= c
            rows.append(row)
        return np.array(rows).reshape(-1, pm.nv)

    # -- inertias ------------------------------------------------------------------------------------
    def spatial_inertia(self, b: int) -> np.ndarray:
        """Body b's spatial inertia at the world origin at qpos0 (Featherstone's [ω; v] order)."""
        m, d = self.model, self.data
        E = np.asarray(d.ximat[b], float).reshape(3, 3)
        Ic = E @ np.diag(np.asarray(m.body_inertia[b], float)) @ E.T
        c, mass = np.asarray(d.xipos[b], float), float(m.body_mass[b])
        C = _skew(c)
        return np.block([[Ic + mass * C @ C.T, mass * C], [mass * C.T, mass * np.eye(3)]])

    def motion(self, j: int) -> np.ndarray:
        """Joint j's motion subspace at qpos0 (6 × its freedoms)."""
        mj, d = self.mj, self.data
        a, p = np.asarray(d.xaxis[j], float), np.asarray(d.xanchor[j], float)
        kind = self.model.jnt_type[j]
        if kind == mj.mjtJoint.mjJNT_HINGE:
            return np.concatenate([a, np.cross(p, a)]).reshape(6, 1)
        if kind == mj.mjtJoint.mjJNT_SLIDE:
            return np.concatenate([np.zeros(3), a]).reshape(6, 1)
        return np.vstack([np.eye(3), _skew(p)])          # a ball about its anchor


def rotor_inertia(tree: MjcfTree, body: int, hinge: int) -> tuple[float, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A rotor body's inertia as its housing feels it, in the world at qpos0: the body's own, with its
    other joints (untied, so free at impact) reduced out by the Schur complement
    I − I S (Sᵀ I S)⁻¹ Sᵀ I; as (mass, centre of mass, inertia about it, hinge axis, a point on it)."""
    m = tree.model
    I = tree.spatial_inertia(body)
    free = [j for j in tree.joints_of_body(body) if j != hinge]
    if free:
        if any(float(m.dof_armature[m.jnt_dofadr[j]]) for j in free):
            raise LegError(f"{tree.where}: rotor body {tree.body_name(body)!r} has armature on a joint other than its hinge")
        S = np.hstack([tree.motion(j) for j in free])
        A = S.T @ I @ S
        if np.linalg.matrix_rank(A) < A.shape[0]:
            raise LegError(f"{tree.where}: rotor body {tree.body_name(body)!r}: its free joints move it without inertia")
        I = I - I @ S @ np.linalg.solve(A, S.T @ I)
    u = np.asarray(tree.data.xaxis[hinge], float)
    p = np.asarray(tree.data.xanchor[hinge], float)
    own = max(float(m.body_mass[body]), 1e-300)
    B = 0.5 * (I[3:, 3:] + I[3:, 3:].T)
    mass = float(np.trace(B)) / 3.0
    scale = max(np.abs(I).max(), 1e-300)
    if np.abs(B - mass * np.eye(3)).max() > 1e-9 * max(mass, own):
        raise LegError(f"{tree.where}: rotor body {tree.body_name(body)!r}: its free joints leave an inertia that is not a "
                       "rigid body's, which legopt cannot represent")
    if mass <= MASS_TOL * own:
        if np.abs(I[0:3, 3:]).max() > 1e-9 * scale:
            raise LegError(f"{tree.where}: rotor body {tree.body_name(body)!r}: its free joints leave an inertia that is not a "
                           "rigid body's, which legopt cannot represent")
        return 0.0, p, 0.5 * (I[0:3, 0:3] + I[0:3, 0:3].T), u, p
    C = I[0:3, 3:] / mass
    c = np.array([C[2, 1], C[0, 2], C[1, 0]])
    Ic = I[0:3, 0:3] - mass * _skew(c) @ _skew(c).T
    return mass, c, 0.5 * (Ic + Ic.T), u, p


@dataclass(frozen=True)
class TreeFrames:
    """Where each MuJoCo body sits in the Pinocchio model: its joint and its frame's placement in that
    joint's frame (rotation, translation)."""

    joint: dict
    placement: dict
    world: dict           # body → (rotation, position) in MuJoCo's world at qpos0

    def joint_frame_of_body(self, b: int) -> tuple[int, tuple[np.ndarray, np.ndarray]]:
        """Body b's Pinocchio joint and the map (R, t) from MuJoCo's world at qpos0 to that joint's
        frame: x_joint = R x + t."""
        Rb, pb = self.world[b]
        Rp, tp = self.placement[b]
        R = Rp @ Rb.T
        return self.joint[b], (R, tp - R @ pb)


def tree_model(tree: MjcfTree, *, skip: set[int], remainders: dict, stance: list):
    """The Pinocchio model of the tree: every body (but the ``skip``ped rotor bodies, whose
    ``remainders`` (mass, com, inertia in the world at qpos0) join their parents rigidly), hinges as
    revolute joints at their anchors, slides and balls as they are, the root's free joint at the origin,
    a BODY frame per body and an OP frame per site and per ``stance`` point (name, body, point in its
    frame); with MuJoCo's armature on every kept freedom."""
    import pinocchio as pin
    mj, m, d = tree.mj, tree.model, tree.data
    pm = pin.Model()
    pm.name = tree.path.stem
    joint, placement, world, frame_of = {0: 0}, {0: (np.eye(3), np.zeros(3))}, {}, {0: 0}
    for b in range(1, m.nbody):
        world[b] = (np.asarray(d.xmat[b], float).reshape(3, 3), np.asarray(d.xpos[b], float))
        if b in skip:
            continue
        parent = int(m.body_parentid[b])
        Rp, tp = placement[parent]
        Rl = np.zeros(9)
        mj.mju_quat2Mat(Rl, np.asarray(m.body_quat[b], float))
        R, t = Rp @ Rl.reshape(3, 3), tp + Rp @ np.asarray(m.body_pos[b], float)   # body frame in its parent's joint frame
        jid, prev = joint[parent], frame_of[parent]
        for j in tree.joints_of_body(b):
            kind = m.jnt_type[j]
            pos = np.asarray(m.jnt_pos[j], float)
            if kind == mj.mjtJoint.mjJNT_FREE:
                model_j, where = pin.JointModelFreeFlyer(), pin.SE3.Identity()
                R, t, pos = np.eye(3), np.zeros(3), np.zeros(3)
            else:
                axis = np.asarray(m.jnt_axis[j], float)
                model_j = {int(mj.mjtJoint.mjJNT_HINGE): lambda: pin.JointModelRevoluteUnaligned(axis),
                           int(mj.mjtJoint.mjJNT_SLIDE): lambda: pin.JointModelPrismaticUnaligned(axis),
                           int(mj.mjtJoint.mjJNT_BALL): pin.JointModelSpherical}[int(kind)]()
                where = pin.SE3(R, t + R @ pos)               # at the anchor, with the body's orientation
            jid = pm.addJoint(jid, model_j, where, tree.joint_name(j))
            dof = int(m.jnt_dofadr[j])
            for k in range(pm.joints[jid].nv):
                pm.armature[pm.joints[jid].idx_v + k] = float(m.dof_armature[dof + k])
            prev = pm.addJointFrame(jid, prev)
            R, t = np.eye(3), -pos                          # the body's frame in this joint's
        if not tree.joints_of_body(b):
            prev = pm.addFrame(pin.Frame(f"{tree.body_name(b)}_fixed", jid, prev, pin.SE3(R, t), pin.FrameType.FIXED_JOINT))
        E = np.zeros(9)
        mj.mju_quat2Mat(E, np.asarray(m.body_iquat[b], float))
        E = E.reshape(3, 3)
        Y = pin.Inertia(float(m.body_mass[b]), np.asarray(m.body_ipos[b], float), E @ np.diag(np.asarray(m.body_inertia[b], float)) @ E.T)
        pm.appendBodyToJoint(jid, Y, pin.SE3(R, t))
        prev = pm.addBodyFrame(tree.body_name(b), jid, pin.SE3(R, t), prev)
        joint[b], placement[b], frame_of[b] = jid, (R, t), prev
    frames = TreeFrames(joint, placement, world)
    for b, (mass, c, I) in remainders.items():          # a skipped rotor's rest joins its housing rigidly
        jh, (R, t) = frames.joint_frame_of_body(int(m.body_parentid[b]))
        lam, V = np.linalg.eigh(0.5 * (I + I.T))
        lam[np.abs(lam) <= 1e-12 * max(float(np.trace(tree.spatial_inertia(b)[0:3, 0:3])), 1e-300)] = 0.0   # rounding of I − J u uᵀ
        if mass > 0 or lam.any():
            pm.appendBodyToJoint(jh, pin.Inertia(mass, R @ c + t, R @ (V @ np.diag(lam) @ V.T) @ R.T), pin.SE3.Identity())
    for s in range(m.nsite):
        b = int(m.site_bodyid[s])
        if b in skip or b == 0:
            continue
        Rs = np.zeros(9)
        mj.mju_quat2Mat(Rs, np.asarray(m.site_quat[s], float))
        R, t = placement[b]
        pm.addFrame(pin.Frame(tree.site_name(s), joint[b], frame_of[b], pin.SE3(R @ Rs.reshape(3, 3), t + R @ np.asarray(m.site_pos[s], float)),
                              pin.FrameType.OP_FRAME))
    for name, b, p in stance:
        R, t = placement[b]
        pm.addFrame(pin.Frame(name, joint[b], frame_of[b], pin.SE3(R, t + R @ np.asarray(p, float)), pin.FrameType.OP_FRAME))
    return pm, frames
