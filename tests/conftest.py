import math

import pytest

from edema_verify.scene import named_scene

GAMMAS = [0.01, 1.0, 100.0, math.inf]


@pytest.fixture
def fig3():
    return named_scene("fig3")


@pytest.fixture
def fig3_small():
    return named_scene("fig3", kinematics="small")
