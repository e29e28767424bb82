"""Tier 1: closed forms the paper states."""
import numpy as np
import pytest

from legopt.core.leg import Body, FreeTorso, Joint, Leg
from legopt.core.shock import shock_matrix, sigma_max, transmission
from conftest import three_link


def test_ideal_leg_transmits_nothing_in_plane():
    leg = three_link()                       # fig3 defaults: a_i b_i = r_i², ankle 90°
    assert leg.planar
    R = transmission(leg)
    assert R.shape == (2, 2)
    assert sigma_max(R) <= 1e-12


@pytest.mark.parametrize("change", [dict(r2=0.16), dict(r1=0.12), dict(ankle_angle=80.0), dict(b1=0.06)])
def test_breaking_any_condition_of_the_ideal_leg_transmits_shock(change):
    assert sigma_max(transmission(three_link(**change))) > 1e-3


def test_ideal_leg_out_of_plane_shock_is_reported_separately():
    R = shock_matrix(three_link())
    assert np.abs(R[:2, 2]).max() < 1e-14 and np.abs(R[2, :2]).max() < 1e-14   # plane decouples
    assert R[2, 2] > 0.1                   # out-of-plane shock is not blocked (the paper says so)


@pytest.mark.parametrize("a,r", [(0.3, 0.1), (0.2, 0.15), (0.05, 0.08)])
def test_single_body_centre_of_percussion(a, r):
    """Eq. (3): an impulse through (a, 0) normal to the x axis turns the body about (−b, 0) with
    ab = r², so a joint there passes nothing to the torso; any other b does."""
    b = r * r / a

    def leg(bj):
        body = Body(1.7, np.zeros(3), 1.7 * r * r * np.eye(3))
        torso = FreeTorso(Body(3.0, [-bj - 0.2, 0.1, 0.0], 0.05 * np.eye(3)))
        return Leg(torso, [Joint([0, 0, 1], [-bj, 0, 0])], [body], P=[a, 0, 0], Q=[-bj - 0.3, 0.2, 0])

    e_y = np.array([0.0, 1.0, 0.0])
    assert np.linalg.norm(shock_matrix(leg(b)) @ e_y) < 1e-13
    assert np.linalg.norm(shock_matrix(leg(1.3 * b)) @ e_y) > 1e-3


def test_a_leg_welded_to_the_torso_passes_the_foot_velocity_on_rigidly():
    """A very stiff gear on a huge rotor locks the joint: the leg and the torso move as one body, so
    R is the rigid-body map between two points of one body (a closed form of its own)."""
    torso = Body(2.0, [0.0, 0.3, 0.0], np.diag([0.03, 0.02, 0.04]))
    foot = Body(1.0, [0.1, -0.2, 0.0], np.diag([0.01, 0.02, 0.015]))
    from legopt.core.leg import Rotor
    # the rotor's energy is ½J(ω_z + n q̇)²: large J and n force q̇ = −ω_z/n → 0
    locked = Rotor(Body(0.0, [0, 0, 0], np.diag([0.0, 0.0, 1e2])), [0, 0, 1], [0, 0, 0], gear=1e6)
    P, Q = np.array([0.15, -0.35, 0.0]), np.array([0.0, 0.5, 0.05])
    R_locked = shock_matrix(Leg(FreeTorso(torso), [Joint([0, 0, 1], [0, 0, 0], locked)], [foot], P, Q))
    # the same two bodies merged into one rigid body
    m = torso.mass + foot.mass
    c = (torso.mass * torso.com + foot.mass * foot.com) / m

    def about(b):
        d = (b.com - c).ravel()
        return b.inertia + b.mass * (d @ d * np.eye(3) - np.outer(d, d))
    merged = Body(m, c, about(torso) + about(foot))
    # a 1-body "leg" whose joint has no effect: the same body hinged to a negligible torso
    tiny = FreeTorso(Body(1e-9, Q, 1e-12 * np.eye(3)))
    R_merged = shock_matrix(Leg(tiny, [Joint([0, 0, 1], Q.ravel() + [0, 0, 0])], [merged], P, Q))
    assert np.allclose(R_locked, R_merged, atol=1e-5)


def test_centre_of_percussion_of_the_ideal_leg_lies_on_p_and_on_the_ankle():
    """The paper's reading of Fig. 2: the foot's centre of percussion about the ankle is P, and the
    lower leg's about the knee is the ankle."""
    from legopt.core.leg import centre_of_percussion
    leg = three_link()
    knee, ankle = leg.joints
    lower, foot = leg.bodies
    np.testing.assert_allclose(centre_of_percussion(foot, ankle), leg.P.ravel(), atol=1e-12)
    np.testing.assert_allclose(centre_of_percussion(lower, knee), ankle.point.ravel(), atol=1e-12)
    off = three_link(r2=0.16)
    assert np.linalg.norm(centre_of_percussion(off.bodies[0], off.joints[0]) - off.joints[1].point.ravel()) > 0.05
