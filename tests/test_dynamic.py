import math

import numpy as np
import pytest

from edema_verify.api import solve
from edema_verify.backends.base import Unsupported
from edema_verify.exact import ExactSmallStrain, LaplaceReference
from edema_verify.scene import named_scene

TIMES = np.array([1e-3, 1e-2, 0.1, 1.0])


@pytest.mark.parametrize("Lp", [0.01, 1.0, 100.0])
def test_fd_mol_matches_laplace_reference_with_order_2(Lp):
    ref = LaplaceReference(Lp)
    p_ex, e_ex = ref.p0(TIMES), ref.e0(TIMES)
    errs = []
    for n in (100, 200, 400):
        s = solve(named_scene("fig5", Lp=Lp, t_end=1.0), "fd", n=n, rtol=1e-9)
        p, e = s.centre(TIMES)
        errs.append([np.max(np.abs(p - p_ex) / np.abs(p_ex)), np.max(np.abs(e - e_ex) / np.abs(e_ex))])
    errs = np.array(errs)
    rates = np.log2(errs[:-1] / errs[1:])
    assert np.all(np.abs(rates - 2.0) < 0.15), rates
    assert errs[-1, 1] < 1e-4


def test_laplace_reference_limits():
    ref = LaplaceReference(4.0)
    assert ref.p0(np.array([20.0]))[0] == pytest.approx(ref.p0_steady(), rel=1e-8)
    steady = ExactSmallStrain(named_scene("fig3", kinematics="small", Lp=4.0, gamma="inf")).eval(np.array([0.0]))
    assert ref.p0_steady() == pytest.approx(steady["p"][0], rel=1e-12)
    t = np.array([1e-6, 1e-5])
    np.testing.assert_allclose(ref.e0(t), 4.0 * t, rtol=1e-2)      # (A.5): e = Lp Y t


@pytest.mark.parametrize("Lp", [0.01, 0.1, 1.0, 10.0, 100.0, 1000.0])
def test_t_ss_backend_against_reference(Lp):
    ref = LaplaceReference(Lp).t_ss()
    s = solve(named_scene("fig5", Lp=Lp, t_end=min(5.0, 50.0 / Lp)), "fd", n=800 if Lp >= 1000 else 400)
    assert abs(s.t_ss() - ref) / ref < 1e-4


def test_consistent_start_and_invariant():
    s = solve(named_scene("fig5", Lp=1.0), "fd", n=200)
    P = s.cells(np.array([0.0]))[0]
    assert np.ptp(P) == 0.0 and P[0] > 0            # uniform p0, and not the inconsistent 0
    assert s.diagnostics["constraint_drift"] < 1e-9
    ev = s.eval(np.array([1.0]), np.array([0.0, 1.0]))
    assert np.all(ev["u"] == 0.0) and np.all(ev["p"] == 0.0)     # u(1) = 0, p(1) = 0 (Γ = ∞)
    assert np.max(np.abs(s.eval(np.linspace(0, 1, 11), np.array([0.0]))["u"])) < 1e-15


def test_dynamic_refused_by_steady_only_backends():
    for name in ("collocation", "fem"):
        with pytest.raises(Unsupported):
            solve(named_scene("fig5"), name)


def test_dynamic_cli_json(capsys):
    import json
    from edema_verify.cli import main
    assert main(["solve", "--scene", "fig5", "--backend", "fd", "--n", "50", "--at", "0,0.5,1",
                 "--times", "0,0.01,1", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["t"] == [0.0, 0.01, 1.0] and isinstance(d["t_ss"], float)
    assert len(d["at"]["p"]) == 3 and len(d["at"]["p"][0]) == 3 and d["at"]["R"] == [0.0, 0.5, 1.0]
    assert main(["solve", "--scene", "fig5", "--backend", "fd", "--times", "0,99"]) == 2
