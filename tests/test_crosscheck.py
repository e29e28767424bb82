"""Tier 3: the articulated recursion against the independent joint-space route."""
import numpy as np
import pytest

from legopt.checks.jointspace import joint_space_shock_matrix
from legopt.core.shock import shock_matrix
from legopt.checks.random_legs import random_leg
from conftest import three_link


@pytest.mark.parametrize("torso", ["free", "given", "constrained"])
@pytest.mark.parametrize("n", range(1, 9))
def test_random_3d_chains_agree_with_joint_space(n, torso):
    rng = np.random.default_rng(1000 * n + len(torso))
    for _ in range(3):
        leg = random_leg(rng, n, torso=torso, rotors=True)
        R, Rj = shock_matrix(leg), joint_space_shock_matrix(leg)
        assert np.abs(R).max() > 1e-3          # not trivially zero
        np.testing.assert_allclose(R, Rj, rtol=0, atol=1e-10)


@pytest.mark.parametrize("angle", [40, 60, 75, 90, 105, 120, 150])
@pytest.mark.parametrize("motor", [{}, dict(ankle_rotor_inertia=1e-4, ankle_gear=10),
                                   dict(ankle_rotor_inertia=1e-4, ankle_gear=-20),
                                   dict(knee_rotor_inertia=1e-4, knee_gear=15),
                                   dict(ankle_rotor_inertia=2e-4, ankle_gear=20, knee_rotor_inertia=1e-4, knee_gear=-10)])
@pytest.mark.parametrize("r2", [0.12, 0.2])
def test_paper_leg_agrees_with_joint_space(angle, motor, r2):
    leg = three_link(ankle_angle=angle, r2=r2, **motor)
    np.testing.assert_allclose(shock_matrix(leg), joint_space_shock_matrix(leg), rtol=0, atol=1e-10)
