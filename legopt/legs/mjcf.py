"""Robot legs from MJCF (MuJoCo's format), read by MuJoCo's own compiler (the ``legopt[sim]`` extra).

MuJoCo's compiler is the reference for what an MJCF means (defaults, includes, inertias from geoms,
reference poses), so legopt reads the compiled ``mujoco.MjModel`` and turns it into a Pinocchio model
of the same tree (``legopt.legs.mjcf_tree``), which ``legopt.legs.urdf``'s ``Robot`` then takes as it
takes a URDF's: the leg is the tree from the root body (the torso, a free joint) to the landing feet
(sites or bodies) and the links of its loops, and the rest of the robot is folded into the torso.
What MuJoCo adds to a URDF is read as follows:

- ``armature`` on a leg joint: ``Joint.armature`` (½ a q̇², the reflected inertia alone, not the
  paper's case 2), a parameter ``<joint>_armature``; on the rest of the robot, in its inertia;
- ``equality/connect`` between two bodies: a loop closed at that point (``legopt.legs.loops``);
  to the world: a stance foot held at that point;
- a rotor body, a leaf body whose hinge an ``equality/joint`` (``q_r = c0 + n q_j``) or a fixed
  tendon's ``equality/tendon`` (Σ coef_k q_k = const) ties to leg joints: a rotor housed in the
  body's parent turning at n Σ c_j q̇_j, with the body's own inertia once its other, free joints are
  reduced out (legopt's own exports give a rotor body tilts and drifts so that only its axial inertia
  counts).  One on its joint's parent about the joint's axis, whose mass lies on the axis, is the
  paper's case 2 and sets the defaults of ``<joint>_rotor_inertia`` and ``<joint>_gear`` (its mass
  and transverse inertia join the housing); any other is attached as it is.  A rotor geared to
  joints of the rest of the robot stays there, its tie a constraint of the rest.

What legopt cannot represent is refused in one line naming it: a model without a free root body,
a second free body, ball or slide joints on the leg, welds, flex and distance equalities, tendons
other than a rotor's tie, and nonlinear joint couplings.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from legopt.core.leg import Body, CoupledRotor, Rotor
from legopt.errors import LegError
from legopt.legs.loops import LoopSpec
from legopt.legs.mjcf_tree import MjcfTree, rotor_inertia, tree_model
from legopt.legs.urdf import Extras, Robot, UrdfLeg, robot_template

PRINCIPAL_TOL = 1e-9     # a rotor's axis is a principal axis of its inertia, its mass on the axis, to this (relative)


@dataclass(frozen=True)
class MjcfRotor:
    """A rotor body of the MJCF: the body, its hinge, the joints it is geared to with their
    coefficients (q̇_r = Σ c_j q̇_j, the gear folded in), its housing (the parent body) and its name
    (the body's)."""

    body: int
    hinge: int
    rates: tuple[tuple[int, float], ...]
    housing: int
    name: str


@dataclass(frozen=True)
class FixedRotor:
    """A rotor attached as the file gives it: its inertia, axis and a point on it in its housing's
    joint frame, housed in leg body ``housing`` (0 the torso), turning at Σ c_j q̇_j over leg joints."""

    name: str
    housing: int
    mass: float
    com: np.ndarray
    inertia: np.ndarray
    axis: np.ndarray
    point: np.ndarray
    rates: tuple[tuple[int, float], ...]

    def at(self, points: list, rots: list) -> CoupledRotor:
        """The rotor at a posture (``LegChain.at``'s joint points and rotations)."""
        if self.housing == 0:
            o, E = np.zeros((3, 1)), np.eye(3)
        else:
            o, E = points[self.housing - 1], rots[self.housing - 1]
        col = lambda v: np.asarray(v, float).reshape(3, 1)
        body = Body(self.mass, o + E @ col(self.com), E @ self.inertia @ E.T)
        return CoupledRotor(Rotor(body, E @ col(self.axis), o + E @ col(self.point), 1.0), self.housing, self.rates, self.name)


@dataclass(frozen=True)
class MjcfLeg:
    """What a problem says about an MJCF leg: the file, the landing feet (sites or bodies), stance
    feet, Q in the root body's frame, the configuration (joint or pattern → angle, radians, as
    MuJoCo's qpos), landing together, planar, loops beyond the file's, and the joints solved to close
    the loops where a configuration leaves them open."""

    mjcf: str
    feet: tuple[str, ...]
    stance: tuple[str, ...] = ()
    Q: tuple[float, float, float] = (0.0, 0.0, 0.0)
    configuration: tuple[tuple[str, float], ...] = ()
    together: bool = False
    planar: bool = False
    loops: tuple[LoopSpec, ...] = ()
    passive: tuple[str, ...] = ()


def find_mjcf(ref: str, *, relative_to: Path | None = None) -> Path:
    """An MJCF by path: absolute, from the working folder, or relative to the problem file."""
    for cand in [Path(ref)] + ([relative_to / ref] if relative_to else []):
        if cand.is_file():
            return cand
    raise LegError(f"mjcf {ref!r}: no such file")


def _rotors(tree: MjcfTree, equalities: list[int], leg: set[int]) -> list[MjcfRotor]:
    """Every equality that gears a rotor body's hinge (a leaf body's, off the leg's bodies ``leg``) to
    other joints, as a rotor; any other joint or tendon equality is refused."""
    mj, m = tree.mj, tree.model
    out = []
    rotor_hinge = lambda j: tree.rotor_hinge(j) and int(m.jnt_bodyid[j]) not in leg
    for e in equalities:
        kind = m.eq_type[e]
        label = tree.eq_name(e)
        if kind == mj.mjtEq.mjEQ_JOINT:
            j1, j2 = int(m.eq_obj1id[e]), int(m.eq_obj2id[e])
            c = np.asarray(m.eq_data[e][0:5], float)
            if j2 < 0:
                raise LegError(f"{tree.where}: equality {label} holds joint {tree.joint_name(j1)!r} at a position; legopt "
                               "cannot model a locked joint (fix it in the file)")
            if np.abs(c[2:]).max() > 0:
                raise LegError(f"{tree.where}: equality {label} couples {tree.joint_name(j1)!r} and {tree.joint_name(j2)!r} "
                               f"nonlinearly (polycoef {c.tolist()}); legopt models a constant gear")
            if rotor_hinge(j1):
                out.append(_rotor(tree, j1, ((j2, float(c[1])),)))
            elif rotor_hinge(j2) and c[1] != 0:
                out.append(_rotor(tree, j2, ((j1, 1.0 / float(c[1])),)))
            else:
                raise LegError(f"{tree.where}: equality {label} ties joints {tree.joint_name(j1)!r} and {tree.joint_name(j2)!r}, "
                               "neither of which is a rotor body's hinge (a leaf body's hinge); legopt cannot model such a coupling")
        else:                                           # a tendon: a rotor tied to a combination of joints
            t = int(m.eq_obj1id[e])
            joints = tree.fixed_tendon(t, label)
            rotor = [j for j, _ in joints if rotor_hinge(j)]
            if int(m.eq_obj2id[e]) >= 0 or len(rotor) != 1:           # one tendon: Σ coef q = const
                raise LegError(f"{tree.where}: equality {label} on tendon {tree.tendon_name(t)!r} is not a rotor's tie "
                               "(one fixed tendon over exactly one rotor body's hinge and the joints it turns with)")
            r = rotor[0]
            cr = dict(joints)[r]
            out.append(_rotor(tree, r, tuple((j, -c / cr) for j, c in joints if j != r)))
    return out


def _rotor(tree: MjcfTree, hinge: int, rates) -> MjcfRotor:
    """The rotor of a rotor body's hinge geared at ``rates``, named after its body."""
    b = int(tree.model.jnt_bodyid[hinge])
    return MjcfRotor(b, hinge, rates, int(tree.model.body_parentid[b]), tree.body_name(b))


def _case_two(tree: MjcfTree, rotor: MjcfRotor) -> tuple[float, float, tuple] | None:
    """(J, n, remainder) where the rotor is the paper's case 2 (one joint, housed in its parent, about
    its axis, its mass on the axis, the axis principal): its axial inertia J, its gear n and the rest
    of its inertia as (m, c, I) in the world at qpos0, which joins the housing; else None."""
    if len(rotor.rates) != 1:
        return None
    (j, n), = rotor.rates
    m = tree.model
    if m.body_weldid[m.body_parentid[m.jnt_bodyid[j]]] != m.body_weldid[rotor.housing]:
        return None                                    # housed elsewhere than the joint's parent
    mass, c, Ic, u, p = rotor_inertia(tree, rotor.body, rotor.hinge)
    a = np.asarray(tree.data.xaxis[j], float)
    scale = max(float(np.trace(Ic)), 1e-300)
    if np.linalg.norm(np.cross(u, a)) > PRINCIPAL_TOL or np.linalg.norm(Ic @ u - (u @ Ic @ u) * u) > PRINCIPAL_TOL * scale:
        return None
    off = (c - p) - u * (u @ (c - p))
    if mass > 0 and np.linalg.norm(off) > PRINCIPAL_TOL * max(1.0, np.linalg.norm(c)):
        return None
    J = float(u @ Ic @ u)
    return J, n * float(np.sign(u @ a)), (mass, c, Ic - J * np.outer(u, u))


def mjcf_template(spec: MjcfLeg, *, relative_to: Path | None = None):
    """A Template for one MJCF leg, as ``legopt.legs.urdf.robot_template`` makes one for a URDF leg,
    with the MJCF's armature, loops, stance connects and rotors (see the module's docstring)."""
    tree = MjcfTree(find_mjcf(spec.mjcf, relative_to=relative_to))
    m = tree.model
    connects, ties = tree.equalities()
    loops, stance = _connects(tree, connects)
    loops += list(spec.loops)
    leg = tree.leg_bodies(list(spec.feet) + [b for lp in loops for b in lp.between],
                          ["foot"] * len(spec.feet) + [f"loop {lp.name!r} link" for lp in loops for _ in lp.between])
    loops = _passive(tree, loops, spec.passive)
    for j in tree.joints_of(leg):
        if m.jnt_type[j] != tree.mj.mjtJoint.mjJNT_HINGE:
            kind = tree.mj.mjtJoint(int(m.jnt_type[j])).name.removeprefix("mjJNT_").lower()
            raise LegError(f"{tree.where}: joint {tree.joint_name(j)!r} on the leg is a {kind} joint; a leg's joints must be hinges")
    on_leg = {tree.joint_name(j) for j in tree.joints_of(leg)}
    leg_rotors, rest_rotors = [], []
    for r in _rotors(tree, ties, leg):
        driven = [tree.joint_name(j) in on_leg for j, _ in r.rates]
        if all(driven):
            leg_rotors.append(r)
        elif not any(driven):
            rest_rotors.append(r)
        else:
            raise LegError(f"{tree.where}: rotor {r.name} turns with joints both on the leg and off it")
    defaults, fixed, remainders = {}, [], {}
    for r in leg_rotors:
        two = _case_two(tree, r)
        joint = tree.joint_name(r.rates[0][0])
        if two is not None and joint not in defaults:
            J, n, rest = two
            defaults[joint] = (J, n)
            remainders[r.body] = rest
        else:
            fixed.append(r)
    pm, frames = tree_model(tree, skip={r.body for r in leg_rotors}, remainders=remainders, stance=stance)
    urdf_spec = UrdfLeg(str(tree.path), tree.body_name(tree.root), spec.feet[0], tuple(spec.stance) + tuple(n for n, _, _ in stance),
                        spec.Q, spec.configuration, None, spec.planar, tuple(spec.feet[1:]), spec.together, tuple(loops))
    robot = Robot(urdf_spec, tree.path, model=pm, kind="mjcf", ties=tree.tie_rows(pm, rest_rotors), offsets=tree.offsets(),
                  digest=tree.digest())
    index = {pm.names[j]: i for i, j in enumerate(robot.chain, 1)}
    armature = {n: float(pm.armature[pm.joints[pm.getJointId(n)].idx_v]) for n in index}
    for r in leg_rotors:
        a = float(m.dof_armature[m.jnt_dofadr[r.hinge]])
        if a:
            if len(r.rates) != 1:
                raise LegError(f"{tree.where}: rotor {r.name}'s hinge has armature {a:g} and turns with several joints; "
                               "legopt's armature is on one joint's own rate")
            (j, c), = r.rates
            armature[tree.joint_name(j)] += a * c * c
    doc = ("Read by MuJoCo's compiler: rotors from the file as the paper's case 2 on " + (", ".join(sorted(defaults)) or "no joint")
           + (f"; rotors attached as given: {', '.join(r.name for r in fixed)}" if fixed else "")
           + (f"; rotors of the rest of the robot: {', '.join(r.name for r in rest_rotors)}" if rest_rotors else "")
           + (f"; stance connects: {', '.join(n for n, _, _ in stance)}" if stance else "")
           + "; armature as MuJoCo's, the reflected inertia on each joint's own rate (<joint>_armature)")
    fixed_rotors = tuple(_fixed(tree, r, robot, index, frames) for r in fixed)
    return robot_template(robot, rotors=defaults, extras=Extras(armature=armature, fixed_rotors=fixed_rotors,
                                                                 angles=tree.offsets(), doc=doc))


def _connects(tree: MjcfTree, connects: list[int]) -> tuple[list[LoopSpec], list[tuple[str, int, np.ndarray]]]:
    """The file's connects: loops between two bodies (two connects between the same two bodies make a
    hinge about the line through them, MuJoCo's way of writing one; more would weld them), and stance
    feet (a body held to the world)."""
    pairs: dict[tuple[int, int], list] = {}
    stance = []
    for e in connects:
        b1, p1, b2, p2 = tree.connect(e)
        if 0 in (b1, b2):
            stance.append((tree.eq_name(e), b1 or b2, p1 if b2 == 0 else p2))
        elif (b2, b1) in pairs:
            pairs[(b2, b1)].append((e, p2, p1))
        else:
            pairs.setdefault((b1, b2), []).append((e, p1, p2))
    loops = []
    for (b1, b2), ends in pairs.items():
        between = (tree.body_name(b1), tree.body_name(b2))
        (e, p1, p2), *more = ends
        if not more:
            loops.append(LoopSpec(tree.eq_name(e), between, (tuple(p1), tuple(p2)), "point"))
        elif len(more) == 1:
            _, q1, q2 = more[0]
            loops.append(LoopSpec(tree.eq_name(e), between, (tuple(p1), tuple(p2)), "revolute", (tuple(q1 - p1), tuple(q2 - p2))))
        else:
            raise LegError(f"{tree.where}: {len(ends)} connects join bodies {between[0]!r} and {between[1]!r}, which welds them; "
                           "legopt models one connect (a ball joint) or two (a hinge) between two bodies")
    return loops, stance


def _passive(tree: MjcfTree, loops: list[LoopSpec], passive) -> list[LoopSpec]:
    """The file's loops with the leg's passive joints that lie on each; a passive joint on none is an
    error."""
    ids = lambda lp: [tree.body_id(b, f"loop {lp.name!r} link") for b in lp.between]
    paths = [tree.path_joints(*ids(lp)) for lp in loops]
    for name in passive:
        if not any(name in p for p in paths):
            raise LegError(f"{tree.where}: passive names {name!r}, which is not a joint of any loop")
    return [lp if lp.passive else replace(lp, passive=tuple(n for n in passive if n in p)) for lp, p in zip(loops, paths)]


def _fixed(tree: MjcfTree, r: MjcfRotor, robot: Robot, index: dict, frames) -> FixedRotor:
    """A rotor attached as the file gives it, in its housing's joint frame."""
    mass, c, Ic, u, p = rotor_inertia(tree, r.body, r.hinge)
    housing, (R, t) = frames.joint_frame_of_body(r.housing)
    h = 0 if housing <= 1 else robot.chain.index(housing) + 1
    return FixedRotor(r.name, h, mass, R @ c + t, R @ Ic @ R.T, R @ u, R @ p + t,
                      tuple((index[tree.joint_name(j)], cj) for j, cj in r.rates))
