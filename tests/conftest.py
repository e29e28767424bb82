import numpy as np
import pytest

from legopt.legs.templates import THREE_LINK


@pytest.fixture
def rng():
    return np.random.default_rng(20200101)


def three_link(**overrides):
    """The paper's leg at the template defaults (user units) with overrides."""
    values = THREE_LINK.defaults() | overrides
    return THREE_LINK.build({k: v * THREE_LINK.spec(k).to_si for k, v in values.items()})


def random_rotation(rng):
    Qm, Rm = np.linalg.qr(rng.normal(size=(3, 3)))
    Qm = Qm * np.sign(np.diag(Rm))
    return Qm if np.linalg.det(Qm) > 0 else -Qm
