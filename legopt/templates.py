"""Parametric legs.  A template maps a dict of SI parameter values (numbers or CasADi symbols) to a
``Leg``; its ``ParamSpec``s carry defaults, units and physical limits in user units (degrees for
angles), which is all the problem layer needs to validate and convert.
"""
from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from legopt import ops
from legopt.leg import Body, FreeTorso, Joint, Leg, LegError, Rotor, compose
from legopt.ops import Array, Scalar

EZ = np.array([[0.0], [0.0], [1.0]])


@dataclass(frozen=True)
class ParamSpec:
    """One template parameter.  ``low``/``high`` are physical limits in user units; ``open_low``
    makes the lower limit strict (a mass must be > 0, a rotor inertia may be 0)."""

    name: str
    default: float
    unit: str
    doc: str
    low: float | None = None
    high: float | None = None
    open_low: bool = False
    open_high: bool = False

    @property
    def to_si(self) -> float:
        return math.pi / 180.0 if self.unit == "deg" else 1.0

    def violation(self, value: float) -> str | None:
        """Why ``value`` (user units) is not physical, or None."""
        if not math.isfinite(value):
            return "must be a finite number"
        if self.low is not None and (value < self.low or (self.open_low and value == self.low)):
            return f"must be {'>' if self.open_low else '>='} {self.low:g} {self.unit}".rstrip()
        if self.high is not None and (value > self.high or (self.open_high and value == self.high)):
            return f"must be {'<' if self.open_high else '<='} {self.high:g} {self.unit}".rstrip()
        return None


@dataclass(frozen=True)
class Part:
    """A part rigidly fixed to a template link, in the link's frame (along, across, normal) [m]:
    a point mass at ``at``, a uniform thin rod from ``at`` to ``to``, or a body of radius of
    gyration ``radius`` (isotropic) centred at ``at``."""

    kind: str
    mass: Scalar
    at: tuple[Scalar, Scalar, Scalar]
    to: tuple[Scalar, Scalar, Scalar] | None = None
    radius: Scalar = 0.0


@dataclass(frozen=True)
class LinkFrame:
    """A link's frame in the world: origin and the columns along, across and normal."""

    origin: Array
    axes: Array

    def point(self, local) -> Array:
        return self.origin + self.axes @ ops.column(local)


def part_body(part: Part, frame: LinkFrame) -> Body:
    """The world-frame rigid body of one part."""
    at = frame.point(part.at)
    if part.kind == "point":
        return Body(part.mass, at, np.zeros((3, 3)))
    if part.kind == "body":
        return Body(part.mass, at, (part.mass * part.radius * part.radius) * np.eye(3))
    if part.kind == "rod":
        d = frame.point(part.to) - at
        return Body(part.mass, at + 0.5 * d, (part.mass / 12.0) * (ops.scalar(d.T @ d) * np.eye(3) - d @ d.T))
    raise LegError(f"part: unknown kind {part.kind!r}; known: point, rod, body")


def with_parts(body: Body, frame: LinkFrame, parts) -> Body:
    """A link's own body composed with the parts fixed to it."""
    return compose([body, *(part_body(p, frame) for p in parts)]) if parts else body


def planar_frame(origin, toward) -> LinkFrame:
    """The frame of a link in the x–y plane: along runs from ``origin`` to ``toward``, normal is z."""
    o, t = ops.column(origin), ops.column(toward)
    d = t - o
    along = d / ops.sqrt(ops.scalar(d.T @ d))
    across = ops.block([[-along[1, 0]], [along[0, 0]], [0.0]])
    return LinkFrame(o, ops.block([[along, across, EZ]]))


Build = Callable[[Mapping[str, Scalar], Mapping[str, tuple[Part, ...]]], Leg]


@dataclass(frozen=True)
class Template:
    """A parametric leg.  ``build(values_si, parts)`` → Leg; ``links`` names the links that parts
    may be fixed to, each with its frame described in ``doc``."""

    name: str
    doc: str
    params: tuple[ParamSpec, ...]
    build: Build
    links: tuple[str, ...] = ()

    def spec(self, name: str) -> ParamSpec:
        for p in self.params:
            if p.name == name:
                return p
        raise KeyError(name)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(p.name for p in self.params)

    def defaults(self) -> dict[str, float]:
        return {p.name: p.default for p in self.params}


def planar_body(m: Scalar, c: Array, r: Scalar) -> Body:
    """A link in the x–y plane with mass m, centre of mass c and radius of gyration r about the
    z axis.  Its out-of-plane inertia is taken as m r² too (isotropic): the in-plane block of R does
    not depend on it, because motion in and out of the plane decouple for a body symmetric about it."""
    return Body(m, c, (m * r * r) * np.eye(3))


def thin_rod(m: Scalar, start: Array, length: Scalar, direction: np.ndarray) -> Body:
    """A uniform thin rod: inertia m L²/12 about every axis normal to it, 0 along it."""
    u = direction.reshape(3, 1) / np.linalg.norm(direction)
    com = start + (length / 2.0) * u
    return Body(m, com, (m * length * length / 12.0) * (np.eye(3) - u @ u.T))


def axial_rotor(J: Scalar, gear: Scalar, point) -> Rotor | None:
    """A massless rotor of axial inertia J spinning about z through ``point`` (a joint centre).
    Numerically zero inertia means no rotor (case 1); a symbolic one is always modelled."""
    if not ops.is_casadi(J) and float(J) == 0.0:
        return None
    return Rotor(Body(0.0, point, J * (EZ @ EZ.T)), EZ, point, gear)


def planar_triangle(L1: Scalar, L2: Scalar, theta: Scalar, what: str) -> tuple[Array, Array]:
    """The middle joint and the top joint of two segments standing on P = origin: the first of length
    L1 from P, the second of length L2 from its end, interior angle ``theta`` between them, the top
    joint straight above P (y up) and the middle one behind (x < 0)."""
    if not ops.is_casadi(L1, L2) and (L1 <= 0 or L2 <= 0):
        raise LegError(f"{what}: segment lengths {L1:g} and {L2:g} must be positive")
    h = ops.sqrt(L1 * L1 + L2 * L2 - 2.0 * L1 * L2 * ops.cos(theta))
    middle = ops.column([-L1 * L2 * ops.sin(theta) / h, (L1 * L1 + h * h - L2 * L2) / (2.0 * h), 0.0])
    top = ops.column([0.0, h, 0.0])
    return middle, top


def _three_link(p: Mapping[str, Scalar], parts: Mapping[str, tuple[Part, ...]] = {}) -> Leg:
    L1, L2 = p["a1"] + p["b1"], p["a2"] + p["b2"]
    A, K = planar_triangle(L1, L2, p["ankle_angle"], "three-link: a1+b1 and a2+b2")
    P = np.zeros((3, 1))
    foot, shank = planar_frame(P, A), planar_frame(A, K)
    thigh = planar_frame(K, K + np.array([[0.0], [1.0], [0.0]]))
    upper = thin_rod(p["upper_mass"], K, p["upper_length"], np.array([0.0, 1.0, 0.0]))
    lower_body = planar_body(p["m2"], shank.point([p["a2"], 0.0, 0.0]), p["r2"])
    foot_body = planar_body(p["m1"], foot.point([p["a1"], 0.0, 0.0]), p["r1"])
    return Leg(
        torso=FreeTorso(with_parts(upper, thigh, parts.get("upper_leg"))),
        joints=(Joint(EZ, K, axial_rotor(p["knee_rotor_inertia"], p["knee_gear"], K), "knee"),
                Joint(EZ, A, axial_rotor(p["ankle_rotor_inertia"], p["ankle_gear"], A), "ankle")),
        bodies=(with_parts(lower_body, shank, parts.get("lower_leg")),
                with_parts(foot_body, foot, parts.get("foot"))),
        P=P,
        Q=K,
        planar=True,
    )


def _length(name: str, default: float, doc: str) -> ParamSpec:
    return ParamSpec(name, default, "m", doc, low=0.0)


THREE_LINK = Template(
    name="three-link",
    doc=("The paper's planar three-link leg (Fig. 2): foot, lower leg, and an upper leg that is a free "
         "thin rod straight up from the knee; P at the origin, the knee directly above it, y up; Q is the knee "
         "as a point of the upper leg.  Reported: the in-plane 2×2 block of R.  Links for parts: foot (origin P, "
         "along → ankle), lower_leg (origin ankle, along → knee), upper_leg (origin knee, along straight up); "
         "across is along rotated +90° about z."),
    params=(
        _length("a1", 0.20, "foot: P to the foot's centre of mass"),
        _length("b1", 0.05, "foot: centre of mass to the ankle"),
        ParamSpec("m1", 2.0, "kg", "foot mass", low=0.0, open_low=True),
        ParamSpec("r1", 0.10, "m", "foot radius of gyration about its centre of mass", low=0.0, open_low=True),
        _length("a2", 0.25, "lower leg: ankle to its centre of mass"),
        _length("b2", 0.16, "lower leg: centre of mass to the knee"),
        ParamSpec("m2", 4.0, "kg", "lower-leg mass", low=0.0, open_low=True),
        ParamSpec("r2", 0.20, "m", "lower-leg radius of gyration about its centre of mass", low=0.0, open_low=True),
        ParamSpec("ankle_angle", 90.0, "deg", "interior angle at the ankle between ankle→P and ankle→knee",
                  low=0.0, high=180.0, open_low=True, open_high=True),
        ParamSpec("upper_length", 0.4, "m", "upper-leg rod length", low=0.0, open_low=True),
        ParamSpec("upper_mass", 5.0, "kg", "upper-leg rod mass", low=0.0, open_low=True),
        ParamSpec("ankle_rotor_inertia", 0.0, "kg m^2", "ankle motor rotor inertia (housed in the lower leg)", low=0.0),
        ParamSpec("ankle_gear", 1.0, "1", "ankle gear ratio n (rotor turns / joint turn)"),
        ParamSpec("knee_rotor_inertia", 0.0, "kg m^2", "knee motor rotor inertia (housed in the upper leg)", low=0.0),
        ParamSpec("knee_gear", 1.0, "1", "knee gear ratio n (rotor turns / joint turn)"),
    ),
    build=_three_link,
    links=("foot", "lower_leg", "upper_leg"),
)

TEMPLATES: dict[str, Template] = {THREE_LINK.name: THREE_LINK}
