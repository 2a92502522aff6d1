import os

# single-threaded BLAS for the suite, as the CLI sets (before numpy loads): OpenBLAS threads busy-wait
# on a shared 2-core machine and slow the small dense and CG solves the tests make
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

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
