"""Real robot legs from URDF, through Pinocchio (the optional extra ``legopt[urdf]``).

A leg is the chain of revolute joints from the URDF's root link (the torso, a free-flyer) to a foot
frame, at a configuration given joint by joint; the rest of the robot (the torso and the other limbs,
with the named stance feet in point contact) is folded into the torso's mobility, eq. (5) without its
outer inverse (``legopt.core.mobility``), so the torso may keep any number of freedoms.  Pinocchio
parses the URDF (fixed joints merged into their parents) and gives the kinematics at each
configuration, numerically; legopt then builds the leg's bodies in the world frame (the base
frame at impact) so that design parameters — added parts, rotor inertias and gear ratios, mass
scales — may be CasADi symbols.  The independent route through Pinocchio's ``crba`` lives in
``legopt.checks.pinocchio``.
"""
from __future__ import annotations

import contextlib
import fnmatch
import math
import os
import sys
import tempfile
import warnings
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field, replace
from functools import lru_cache
from pathlib import Path

import numpy as np

from legopt.core import ops
from legopt.core.leg import Body, ConstrainedTorso, Foot, Joint, Leg, rotor_about
from legopt.errors import LegError, LegoptWarning, did_you_mean
from legopt.legs.chain import Kinematics, LegChain, frame_choices, link_frame
from legopt.legs.inspection import feet_hint
from legopt.legs.loops import Loops, LoopSpec, closure, resolve
from legopt.legs.params import ParamSpec
from legopt.legs.robotfiles import find_urdf, robot_data_root  # noqa: F401 (read here by callers)
from legopt.legs.parts import NO_PARTS, Part, with_parts
from legopt.legs.templates import Template
from legopt.legs.urdf_checks import check_urdf, unrealisable

REVOLUTE = ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned",
            "JointModelRUBX", "JointModelRUBY", "JointModelRUBZ", "JointModelRevoluteUnboundedUnaligned")


def _pin():
    try:
        import pinocchio
    except ImportError:
        raise LegError("URDF legs need Pinocchio: pip install 'legopt[urdf]'") from None
    return pinocchio


@dataclass(frozen=True)
class UrdfLeg:
    """What a problem says about a URDF leg."""

    urdf: str
    base: str
    foot: str
    stance: tuple[str, ...] = ()
    Q: tuple[float, float, float] = (0.0, 0.0, 0.0)     # in the base frame [m]
    configuration: tuple[tuple[str, float], ...] = ()    # joint name or glob pattern → angle [rad]
    srdf: str | None = None                              # rotor parameters (Pinocchio's rotor_params)
    planar: bool = False                                 # report the in-plane (base x–y) 2×2 R
    more_feet: tuple[str, ...] = ()                      # further feet landing with ``foot``
    together: bool = False                               # the feet land with one common velocity step
    loops: tuple[LoopSpec, ...] = ()                     # loops closed on the URDF's (cut) tree
    package_dirs: tuple[str, ...] = ()                   # folders package:// URIs resolve through (legopt.legs.robotfiles)
    xacro_args: tuple[tuple[str, str], ...] = ()         # a xacro file's arguments

    @property
    def feet(self) -> tuple[str, ...]:
        """Every landing foot's frame, ``foot`` first."""
        return (self.foot,) + self.more_feet


@contextlib.contextmanager
def _c_stderr() -> Iterator[list[str]]:
    """File descriptor 2 caught for the block, its text given after (``said[0]``): urdfdom, behind
    Pinocchio, writes its own multi-line complaints there, which legopt puts in its one line."""
    said: list[str] = []
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with tempfile.TemporaryFile() as tmp:
            os.dup2(tmp.fileno(), 2)
            try:
                yield said
            finally:
                os.dup2(saved, 2)
                tmp.seek(0)
                said.append(tmp.read(1 << 16).decode("utf-8", "replace"))
    finally:
        os.close(saved)


def _urdfdom_lines(text: str) -> list[str]:
    """urdfdom's complaints without its own furniture: "Error:" and the "at line N in FILE.cpp"
    lines that say where in urdfdom's source, not where in the user's file."""
    out = []
    for line in text.splitlines():
        line = line.strip().removeprefix("Error:").strip()
        if line and not (line.startswith("at line ") and " in " in line):
            out.append(line)
    return out


class Robot:
    """One parsed URDF with the leg's chain resolved and checked.  ``model`` is a Pinocchio model
    parsed already (from an MJCF, whose compiler has judged its inertias); ``kind`` names the file's
    format in errors; ``ties`` are rows T q̇ = 0 over the model's velocity (rotors geared to joints
    of the rest of the robot), added to the rest's contacts; ``offsets`` the angle per joint at which
    the model's pose is written (angles given to ``q`` are measured as the file measures them);
    ``digest`` what the robot is, hashed (default: the file's bytes; an MJCF's, its text and the
    files it includes, ``MjcfTree.digest``)."""

    def __init__(self, spec: UrdfLeg, path: Path, model=None, kind: str = "urdf", ties: np.ndarray | None = None,
                 offsets: Mapping[str, float] | None = None, digest: str | None = None) -> None:
        pin = _pin()
        self.pin, self.spec, self.path, self.kind = pin, spec, path, kind
        self.digest = digest
        self.offsets = dict(offsets or {})      # joint → the angle its file's pose is written at (MJCF's qpos0)
        unphysical = None
        if model is None:
            unphysical = check_urdf(path)
            with _c_stderr() as urdfdom:
                try:
                    model = pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer())
                except (RuntimeError, ValueError) as err:
                    failed = err
                else:
                    failed = None
            if failed is not None:
                said = "; ".join(_urdfdom_lines(urdfdom[0] + "\n" + str(failed)))
                raise LegError(f"urdf {path.name}: Pinocchio could not parse it: {said[:300]}") from None
        self.model = m = model
        self.ties = np.zeros((0, m.nv)) if ties is None else np.asarray(ties, float).reshape(-1, m.nv)
        root = self.link_of(1)
        if spec.base != root:
            known = {f.name for f in m.frames}
            what = f"is not a link of it{did_you_mean(spec.base, known)}" if spec.base not in known else "is not its root link"
            raise LegError(f"{kind} {path.name}: base {spec.base!r} {what}; legopt takes the root link {root!r} as the torso")
        paths = [self._chain(f, "foot") for f in spec.feet]
        for f, other in ((f, g) for i, f in enumerate(spec.feet) for g in spec.feet[:i]):
            if f == other:
                raise LegError(f"{kind} {path.name}: foot {f!r} is named twice")
        through = [self._link_chain(link, lp.name) for lp in spec.loops for link in lp.between]   # a loop's links join the leg
        self.chain = tuple(sorted(set().union(*paths, *through)))      # Pinocchio numbers a parent before its children
        self.links = tuple(self.link_of(j) for j in self.chain)
        position = {j: i for i, j in enumerate(self.chain, 1)}
        self.parents = tuple(position.get(int(m.parents[j]), 0) for j in self.chain)   # λ(i) in the leg, 0 the base
        self.foot_bodies = tuple(position[path[-1]] for path in paths)
        for j in self.chain:
            kind = m.joints[j].shortname()
            if kind not in REVOLUTE:
                raise LegError(f"{self.kind} {path.name}: joint {m.names[j]!r} of the leg is {kind}; a leg's joints must be revolute (fixed ones are merged)")
            if m.inertias[j].mass <= 0:
                raise LegError(f"{self.kind} {path.name}: link {self.link_of(j)!r} has no inertial element (mass 0 after merging fixed children)")
        leg = set(self.chain)
        for j in range(2, m.njoints):
            if j not in leg and any(a in leg for a in m.supports[j]):
                raise LegError(f"{self.kind} {path.name}: joint {m.names[j]!r} branches off the leg; a leg is the joints from "
                               "the base to its landing feet and its loops' links")
        if unphysical is not None:
            self._judge_inertias(unphysical)
        self.stance = tuple(self._stance(f) for f in spec.stance)
        self.revolute = tuple(m.names[j] for j in range(2, m.njoints) if m.joints[j].shortname() in REVOLUTE)
        self.loops = tuple(resolve(self, lp) for lp in spec.loops)

    def _judge_inertias(self, unphysical: dict[str, str]) -> None:
        """The bodies legopt models on the leg (each link with the fixed links merged into it) must be
        realisable, else ``LegError``; an unrealisable URDF inertia anywhere is a warning (the merged
        body it belongs to may still be real: HyQ's feet carry placeholders inside real lower legs).
        Rounding is judged against the robot's own inertia scale (``urdf_checks.unrealisable``), and
        a principal moment below zero only by rounding is made zero in the model (Pinocchio's own
        ``Inertia`` refuses it): a body with no rotational inertia about that axis."""
        m = self.model
        eig = [np.linalg.eigh(0.5 * (I + I.T)) for I in (np.array(m.inertias[j].inertia) for j in range(1, m.njoints))]
        scale = max((float(np.abs(lam).max()) for lam, _ in eig), default=0.0)
        for j, (lam, V) in enumerate(eig, 1):
            if lam[0] < 0 and not unrealisable(lam, scale):
                I = m.inertias[j]
                m.inertias[j] = self.pin.Inertia(I.mass, I.lever, V @ np.diag(np.maximum(lam, 0.0)) @ V.T)
        for j, link in zip(self.chain, self.links):
            lam = eig[j - 1][0]
            if unrealisable(lam, scale):
                said = next((why for name, why in unphysical.items() if self._joint_of_link(name) == j), "")
                raise LegError(f"urdf {self.path.name}: link {link!r} (with the fixed links merged into it) has principal "
                               f"moments {lam[0]:.4g}, {lam[1]:.4g}, {lam[2]:.4g}, which no real body has" + (f"; {said}" if said else ""))
        off = [link for link in unphysical if self._joint_of_link(link) not in self.chain]
        for link, why in unphysical.items():
            if link not in off:
                warnings.warn(LegoptWarning(f"{why}; on the leg, inside a realisable merged body, so it is modelled as given"),
                              stacklevel=2)
        if len(off) == 1:
            warnings.warn(LegoptWarning(f"{unphysical[off[0]]}; not on the leg, so it is modelled as given"), stacklevel=2)
        elif off:                         # one line for them all: placeholders off the leg are common (ANYmal C has five)
            names = ", ".join(repr(n) for n in off[:3]) + (", …" if len(off) > 3 else "")
            warnings.warn(LegoptWarning(f"urdf {self.path.name}: {len(off)} links ({names}) have inertias no real body has; "
                                        "not on the leg, so they are modelled as given"), stacklevel=2)

    def _joint_of_link(self, link: str) -> int:
        m = self.model
        return m.frames[m.getFrameId(link)].parentJoint if m.existFrame(link) else 0

    def link_of(self, j: int) -> str:
        """The URDF link a Pinocchio joint moves: the first BODY frame after its JOINT frame."""
        frames = self.model.frames
        for k, f in enumerate(frames):
            if f.parentJoint == j and f.type == self.pin.FrameType.BODY and frames[k - 1].type == self.pin.FrameType.JOINT:
                return f.name
        return self.model.names[j]

    def frame_id(self, name: str, what: str) -> int:
        """The Pinocchio frame id of ``name``; ``what`` says what the frame is for, in the error."""
        if not self.model.existFrame(name):
            raise LegError(f"{self.kind} {self.path.name}: {what} frame {name!r} does not exist{feet_hint(self.model, name)}")
        return self.model.getFrameId(name)

    def _chain(self, foot: str, what: str) -> tuple[int, ...]:
        f = self.frame_id(foot, what)
        j = self.model.frames[f].parentJoint
        chain = [int(a) for a in self.model.supports[j] if a > 1]
        if j <= 1 or not chain:
            raise LegError(f"{self.kind} {self.path.name}: {what} frame {foot!r} is not in the base link's subtree of joints "
                           f"(it is fixed to {'the base' if j == 1 else 'the world'})")
        return tuple(chain)

    def _stance(self, foot: str) -> int:
        chain = self._chain(foot, "stance foot")
        if set(chain) & set(self.chain):
            raise LegError(f"{self.kind} {self.path.name}: stance foot {foot!r} is on the leg itself")
        return self.frame_id(foot, "stance foot")

    # -- loops ------------------------------------------------------------------------------------
    def _link(self, link: str, loop: str) -> int:
        """The Pinocchio joint that moves ``link`` (1: the base), for a loop's error messages."""
        m = self.model
        if not (m.existFrame(link) and m.frames[m.getFrameId(link)].type == self.pin.FrameType.BODY):
            raise LegError(f"{self.kind} {self.path.name}: loop {loop!r}: between names {link!r}, which is not a link of it")
        return int(m.frames[m.getFrameId(link)].parentJoint)

    def _link_chain(self, link: str, loop: str) -> tuple[int, ...]:
        return tuple(int(a) for a in self.model.supports[self._link(link, loop)] if a > 1)

    def body(self, link: str, loop: str) -> int:
        """The leg body (0 the torso) a loop's link belongs to."""
        j = self._link(link, loop)
        return 0 if j == 1 else self.chain.index(j) + 1

    def ends(self, points: list, rots: list, feet: list) -> list:
        """The point each leg link runs towards: its first child joint on the leg, else its foot, else
        its point of a loop."""
        out = []
        for i in range(1, len(self.chain) + 1):
            child = next((k for k, p in enumerate(self.parents) if p == i), None)
            if child is not None:
                out.append(points[child])
            elif i in self.foot_bodies:
                out.append(feet[self.foot_bodies.index(i)])
            else:
                lp = next(lp for lp in self.loops if i in (lp.a, lp.b))
                local = lp.pa if lp.a == i else lp.pb
                column = ops.is_casadi(points[i - 1]) or np.ndim(points[i - 1]) == 2
                out.append(points[i - 1] + rots[i - 1] @ (local.reshape(3, 1) if column else local))
        return out

    # -- kinematics at a configuration (numeric, cached) ------------------------------------------
    def q(self, angles: Mapping[str, float]) -> np.ndarray:
        pin, m = self.pin, self.model
        q = pin.neutral(m)
        for name, a in angles.items():
            a = a - self.offsets.get(name, 0.0)
            j = m.getJointId(name)
            iq, nq = m.joints[j].idx_q, m.joints[j].nq
            if nq == 1:
                q[iq] = a
            else:                                    # unbounded revolute: (cos, sin)
                q[iq], q[iq + 1] = math.cos(a), math.sin(a)
        return q

    @lru_cache(maxsize=64)
    def at(self, angles: tuple[tuple[str, float], ...]) -> "Kinematics":
        return Kinematics(self, self.q(dict(angles)))


@dataclass(frozen=True)
class UrdfTemplate(Template):
    """A template whose leg comes from a parsed URDF; ``robot`` is that parse, for the routes that
    check legopt against Pinocchio (``legopt.checks.pinocchio``) and for exports."""

    robot: Robot | None = None
    configured_by: Mapping[str, str] = field(default_factory=dict)   # joint → the configuration pattern that set it


def _srdf_rotors(spec: UrdfLeg, robot: Robot, relative_to: Path | None) -> dict[str, tuple[float, float]]:
    """The SRDF's rotor parameters (joint → (inertia, gear)) for the leg's joints; rotors of joints
    off the leg are a warning (legopt models the rest of the robot without rotors)."""
    if spec.srdf is None:
        return {}
    from legopt.legs.srdf import read_rotors
    path = Path(spec.srdf)
    if not path.is_absolute() and relative_to is not None and not path.is_file():
        path = relative_to / path
    rotors = read_rotors(path)
    leg = {robot.model.names[j] for j in robot.chain}
    unknown = [n for n in rotors if not robot.model.existJointName(n)]
    if unknown:
        raise LegError(f"srdf {path.name}: rotor_params for {', '.join(map(repr, unknown))}, not joints of {robot.path.name}")
    off = [n for n, (J, _) in rotors.items() if n not in leg and J > 0]
    if off:
        warnings.warn(LegoptWarning(f"srdf {path.name}: rotors of {', '.join(off)} are off the leg; legopt models the "
                                    "rest of the robot without rotors"), stacklevel=3)
    return {n: v for n, v in rotors.items() if n in leg}


def joint_limits(robot: Robot, name: str) -> tuple[float, float] | None:
    """A revolute joint's URDF limits in degrees, as Pinocchio read them; None for a continuous
    joint or one whose limits are not a finite interval."""
    m = robot.model
    j = m.joints[m.getJointId(name)]
    if j.nq != 1:
        return None
    lo, hi = float(m.lowerPositionLimit[j.idx_q]), float(m.upperPositionLimit[j.idx_q])
    return (math.degrees(lo), math.degrees(hi)) if math.isfinite(lo) and math.isfinite(hi) and lo < hi else None


def _angle_specs(robot: Robot, config: Mapping[str, float], defaults: Mapping[str, float]) -> list[ParamSpec]:
    return [ParamSpec(f"q_{n}", math.degrees(config.get(n, defaults.get(n, 0.0))), "deg", f"joint {n} angle at impact", low=-360.0, high=360.0,
                      limits=joint_limits(robot, n))
            for n in robot.revolute]


def _configuration(robot: Robot, spec: UrdfLeg) -> dict[str, float]:
    """The landing configuration's angles by joint, from the patterns as written (later ones win)."""
    for name, a in spec.configuration:
        if not math.isfinite(a):
            raise LegError(f"{robot.kind}: configuration.{name} = {a!r} is not finite")
    config: dict[str, float] = {}
    for pattern, a in spec.configuration:
        hits = fnmatch.filter(robot.revolute, pattern)
        if not hits:
            raise LegError(f"{robot.kind} {robot.path.name}: configuration {pattern!r} matches no revolute joint; "
                           f"joints: {', '.join(robot.revolute)}")
        config |= dict.fromkeys(hits, a)
    return config


def _configured_by(robot: Robot, spec: UrdfLeg) -> dict[str, str]:
    """Per configured joint, the configuration pattern that set it (the last that matches, as written)."""
    out: dict[str, str] = {}
    for pattern, _ in spec.configuration:
        out |= dict.fromkeys(fnmatch.filter(robot.revolute, pattern), pattern)
    return out


def urdf_template(spec: UrdfLeg, *, relative_to: Path | None = None) -> Template:
    """A Template for one URDF leg: joint angles (numeric, per scenario), and per leg joint a rotor
    (``<joint>_rotor_inertia``, ``<joint>_gear``) and per leg link a ``<link>_mass_scale``."""
    for name, a in spec.configuration:
        if not math.isfinite(a):
            raise LegError(f"urdf: configuration.{name} = {a!r} is not finite")
    robot = Robot(spec, find_urdf(spec.urdf, relative_to=relative_to, package_dirs=spec.package_dirs,
                                  xacro_args=dict(spec.xacro_args)))
    return robot_template(robot, rotors=_srdf_rotors(spec, robot, relative_to))


@dataclass(frozen=True)
class Extras:
    """What a robot description adds to a leg beyond URDF's: per joint a MuJoCo armature and an angle
    default, rotors that are not parameters (each with ``at(points, rots)`` → a ``CoupledRotor`` at
    the posture), a default angle per joint, and a doc sentence."""

    armature: Mapping[str, float] = field(default_factory=dict)
    fixed_rotors: tuple = ()
    angles: Mapping[str, float] = field(default_factory=dict)
    doc: str = ""


def _robot_params(robot: Robot, rotors: Mapping[str, tuple[float, float]], extras: Extras) -> list[ParamSpec]:
    """The parameters of a robot's leg (``robot_template``), with their defaults."""
    m = robot.model
    params = _angle_specs(robot, _configuration(robot, robot.spec), extras.angles)
    for j in robot.chain:
        n = m.names[j]
        J, gear = rotors.get(n, (0.0, 1.0))
        params += [ParamSpec(f"{n}_rotor_inertia", J, "kg m^2", f"{n} rotor inertia (housed in its parent)", low=0.0),
                   ParamSpec(f"{n}_gear", gear, "", f"{n} gear ratio n")]
        if extras.armature:
            params.append(ParamSpec(f"{n}_armature", extras.armature.get(n, 0.0), "kg m^2",
                                    f"{n} armature (MuJoCo's: the reflected inertia on the joint's own rate)", low=0.0))
    return params + [ParamSpec(f"{link}_mass_scale", 1.0, "", f"scale of link {link}'s mass and inertia", low=0.0, open_low=True)
                     for link in robot.links]


def robot_template(robot: Robot, *, rotors: Mapping[str, tuple[float, float]], extras: Extras | None = None) -> Template:
    """The Template of a parsed robot's leg: ``q_<joint>`` for every revolute joint (degrees), per leg
    joint ``<joint>_rotor_inertia`` and ``<joint>_gear`` (defaults from ``rotors``: joint → (J, n)),
    per leg link ``<link>_mass_scale``, and for a file with armature ``<joint>_armature``."""
    spec, m = robot.spec, robot.model
    extras = extras or Extras()
    params = _robot_params(robot, rotors, extras)
    chain = LegChain(robot)
    leg_joints = [m.names[j] for j in robot.chain]
    off = [robot.offsets.get(n, 0.0) for n in leg_joints]

    def joint_frames(q: list) -> tuple[list, list]:
        points, _, rots, _, _ = chain.at(q)
        return points, rots

    loops = Loops(robot.loops, joint_frames, len(leg_joints), leg_joints) if robot.loops else None
    neutral = robot.at(tuple((n, robot.offsets.get(n, 0.0)) for n in robot.revolute))
    choices = [frame_choices(neutral.points, neutral.axes, neutral.R, neutral.robot_ends, i) for i in range(len(robot.chain))]
    where = f"{robot.kind} {robot.path.name}"

    def angles(p: Mapping) -> list:
        """The leg's joint angles from the file's pose (``q_<joint>`` less the offset)."""
        return [p[f"q_{n}"] - o for n, o in zip(leg_joints, off)]

    def build(p: Mapping, parts: Mapping[str, tuple[Part, ...]] = NO_PARTS) -> Leg:
        rest = []
        for n in robot.revolute:
            v = p[f"q_{n}"]
            if n in leg_joints:
                rest.append((n, robot.offsets.get(n, 0.0)))    # the rest of the robot does not depend on the leg's own angles
            elif ops.is_casadi(v):
                raise LegError(f"{robot.kind}: joint angle q_{n} is off the leg and cannot be a design variable "
                               "(Pinocchio evaluates the rest of the robot); vary it by scenario")
            else:
                rest.append((n, float(v)))
        k = robot.at(tuple(rest))
        q = angles(p) if loops is None else loops.closed(angles(p), where)
        points, axes, rots, inertias, feet = chain.at(q)
        ends = robot.ends(points, rots, feet)
        joints, bodies = [], []
        for i, (j, link) in enumerate(zip(robot.chain, robot.links)):
            n = m.names[j]
            mass, com, Ic = inertias[i]
            s = p[f"{link}_mass_scale"]
            body = Body(s * mass, com, s * Ic)
            u = axes[i]
            joints.append(Joint(u, points[i], rotor_about(p[f"{n}_rotor_inertia"], p[f"{n}_gear"], u, points[i]), n,
                                p[f"{n}_armature"] if extras.armature else 0.0))
            bodies.append(with_parts(body, link_frame(points, axes, rots, ends, i, *choices[i]), parts.get(link)))
        torso = ConstrainedTorso(k.H_rest, k.J_rest, k.K_rest)
        if spec.planar:
            tilted = [n for n, u in zip(leg_joints, axes) if not ops.is_casadi(u) and np.linalg.norm(np.asarray(u, float)[0:2]) > 1e-12]
            if tilted:
                raise LegError(f"{where}: leg.planar needs every leg joint's axis along the base's z; "
                               f"{', '.join(tilted)} {'is' if len(tilted) == 1 else 'are'} not, at this configuration")
        landing = (tuple(Foot(b, x, f) for b, x, f in zip(robot.foot_bodies, feet, spec.feet))
                   if len(feet) > 1 or robot.foot_bodies[0] != len(joints) else ())
        closures = tuple(closure(lp, points, rots) for lp in robot.loops)
        leg = Leg(torso, tuple(joints), tuple(bodies), feet[0], chain.Q, planar=spec.planar, parents=robot.parents,
                  feet=landing, together=spec.together, closures=closures)
        return replace(leg, rotors=leg.rotors + tuple(r.at(points, rots) for r in extras.fixed_rotors)) if extras.fixed_rotors else leg

    def gaps(p: Mapping) -> dict[str, list]:
        return loops.gaps(angles(p))

    extents = dict(zip(robot.links, neutral.extents))  # any configuration

    doc = (f"{robot.path.name}: leg {' → '.join(m.names[j] for j in robot.chain)} to "
           + (f"foot {spec.foot!r}" if len(spec.feet) == 1 else f"feet {', '.join(map(repr, spec.feet))} landing "
              + ("together" if spec.together else "at once")) + ", torso "
           f"{spec.base!r} free-flying" + (f", stance feet {', '.join(spec.stance)}" if spec.stance else ", no other foot in contact")
           + (f", loops {', '.join(lp.name + (' (planar)' if lp.normal is not None else '') for lp in robot.loops)} closed on its tree"
              if robot.loops else "")
           + ".  Links for parts (frame: origin the link's joint, along → the next joint or the foot): " + ", ".join(robot.links)
           + (f".  {extras.doc}" if extras.doc else ""))
    loop_angles = frozenset(f"q_{leg_joints[i - 1]}" for i in loops.angles) if loops else frozenset()
    import hashlib
    identity = (robot.kind, str(robot.path.resolve()), robot.digest or hashlib.sha256(robot.path.read_bytes()).hexdigest(), spec.base, spec.feet,
                spec.stance, spec.Q, spec.planar, spec.together, spec.loops)   # not the configuration, nor the SRDF: they give defaults
    return UrdfTemplate(name=f"{robot.kind} {robot.path.name}", doc=doc, params=tuple(params), build=build, identity=identity,
                        links=robot.links, body_names=(spec.base,) + robot.links, joints=tuple(leg_joints), angle=f"q_{m.names[robot.chain[-1]]}", extents=extents,
                        numeric_only=frozenset(f"q_{n}" for n in robot.revolute if n not in leg_joints), robot=robot,
                        gaps=gaps if loops else None, loop_angles=loop_angles, configured_by=_configured_by(robot, spec))
