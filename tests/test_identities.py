"""Tier 2: identities — invariances, the case-2 → case-1 reduction, articulated inertias SPD."""
from dataclasses import replace

import numpy as np
import pytest

from legopt.core.leg import Body, Joint, Leg, Rotor
from legopt.core.shock import articulated_chain, joint_step, shock_matrix, sigma_max
from legopt.checks.random_legs import random_leg
from conftest import random_rotation, three_link

TORSOS = ["free", "given", "constrained"]


@pytest.mark.parametrize("torso", TORSOS)
def test_translating_the_world_frame_leaves_R_unchanged(rng, torso):
    for n in (1, 3, 6):
        leg = random_leg(rng, n, torso=torso)
        moved = leg.transformed(np.eye(3), rng.normal(scale=2.0, size=3))
        np.testing.assert_allclose(shock_matrix(moved), shock_matrix(leg), atol=1e-11)


@pytest.mark.parametrize("torso", TORSOS)
def test_rotating_the_world_frame_rotates_R_with_it(rng, torso):
    for n in (1, 4, 7):
        leg = random_leg(rng, n, torso=torso)
        E = random_rotation(rng)
        R, R2 = shock_matrix(leg), shock_matrix(leg.transformed(E, rng.normal(size=3)))
        np.testing.assert_allclose(R2, E @ R @ E.T, atol=1e-11)
        assert abs(sigma_max(R2) - sigma_max(R)) < 1e-11


def test_rotating_the_paper_leg_out_of_its_plane_keeps_the_full_R(rng):
    leg = three_link(ankle_angle=70, r2=0.15, ankle_rotor_inertia=1e-4, ankle_gear=15)
    E = random_rotation(rng)
    np.testing.assert_allclose(shock_matrix(leg.transformed(E, [0.3, -1, 2])), E @ shock_matrix(leg) @ E.T, atol=1e-12)


def _flip(joint: Joint) -> Joint:
    rotor = joint.rotor and replace(joint.rotor, axis=-joint.rotor.axis)
    return replace(joint, axis=-joint.axis, rotor=rotor)


@pytest.mark.parametrize("torso", TORSOS)
def test_flipping_a_joint_axis_with_its_rotor_axis_leaves_R_unchanged(rng, torso):
    leg = random_leg(rng, 5, torso=torso, rotors=True)
    assert any(j.rotor is not None for j in leg.joints)
    R = shock_matrix(leg)
    for i in range(leg.n):
        joints = list(leg.joints)
        joints[i] = _flip(joints[i])
        np.testing.assert_allclose(shock_matrix(replace(leg, joints=tuple(joints))), R, atol=1e-11)


def test_flipping_only_the_rotor_axis_is_a_different_gear_sign(rng):
    """A control for the test above: reversing the rotor alone is not an identity."""
    leg = random_leg(rng, 3, torso="free", rotors=True)
    i = next(k for k, j in enumerate(leg.joints) if j.rotor is not None and abs(j.rotor.gear) > 1)
    joints = list(leg.joints)
    joints[i] = replace(joints[i], rotor=replace(joints[i].rotor, axis=-joints[i].rotor.axis))
    assert np.abs(shock_matrix(replace(leg, joints=tuple(joints))) - shock_matrix(leg)).max() > 1e-6


def test_case_2_reduces_to_case_1_for_direct_drive(rng):
    """Appendix: with n = 1 and s_r = s, eqs. (24)–(26) agree with (20)–(21) once the rotor's inertia
    is counted in body 1."""
    for _ in range(10):
        leg = random_leg(rng, 2, torso="given", rotors=False)
        IA0 = articulated_chain(leg)[0][0]
        joint, body = leg.joints[0], leg.bodies[0]
        rb = Body(0.4, joint.point.ravel() + rng.normal(scale=0.05, size=3), np.diag([1e-3, 2e-3, 3e-3]))
        direct = replace(joint, rotor=Rotor(rb, joint.axis, joint.point, gear=1.0))
        A2, IA2 = joint_step(IA0, body.spatial_inertia(), direct)
        A1, IA1 = joint_step(IA0, body.spatial_inertia() + rb.spatial_inertia(), joint)
        np.testing.assert_allclose(A2, A1, atol=1e-12)
        np.testing.assert_allclose(IA2, IA1, atol=1e-12)


@pytest.mark.parametrize("torso", ["given", "constrained"])
def test_articulated_inertias_are_symmetric_positive_definite(rng, torso):
    for n in range(1, 9):
        IA, _ = articulated_chain(random_leg(rng, n, torso=torso, rotors=True))
        for M in IA:
            assert np.abs(M - M.T).max() <= 1e-11 * np.abs(M).max()
            assert np.linalg.eigvalsh(0.5 * (M + M.T)).min() > 0


def test_propagators_map_child_velocity_to_parent_through_the_joint(rng):
    """Eq. (19): v_parent − v_child lies along s, and the joint passes no impulse along s (eq. 17)."""
    leg = random_leg(rng, 4, torso="given", rotors=False)
    IA, A = articulated_chain(leg)
    for i, joint in enumerate(leg.joints):
        v = rng.normal(size=(6, 1))
        dv = A[i] @ v - v
        s = joint.s
        assert np.linalg.norm(dv - s * (s.T @ dv) / (s.T @ s)) < 1e-12
        assert abs((s.T @ IA[i] @ A[i] @ v).item()) < 1e-10
