import math

import numpy as np
import pytest

from edema_verify.api import solve
from edema_verify.backends.base import Unsupported
from edema_verify.exact import ExactSmallStrain, LaplaceReference
from edema_verify.norms import field_scale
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
    P = s.states(np.array([0.0]))[0]
    assert np.ptp(P) <= 1e-12 * P[0] and P[0] > 0     # uniform p0 (to rounding), not the inconsistent 0
    assert s.diagnostics["constraint_drift"] < 1e-9
    ev = s.eval(np.array([1.0]), np.array([0.0, 1.0]))
    assert np.all(ev["u"] == 0.0) and np.all(ev["p"] == 0.0)     # u(1) = 0, p(1) = 0 (Γ = ∞)
    assert np.max(np.abs(s.eval(np.linspace(0, 1, 11), np.array([0.0]))["u"])) < 1e-15


def test_dynamic_refused_by_steady_only_backends():
    for name in ("collocation", "spectral"):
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


@pytest.mark.parametrize("Lp", [0.01, 1.0, 100.0])
@pytest.mark.parametrize("backend,order", [("fem", 3.0), ("fem-p1", 2.0)])
def test_fem_mol_matches_laplace_reference(backend, order, Lp):
    """Centre values converge at the L² order or better (P2 is superconvergent
    at r = 0: observed 3.5–4.4); P2 at 100 elements is within 1e-5. P1's centre
    values converge like h² log(1/h) in the r²-weighted problem (e(0, t) rates
    1.83, 1.85, 1.86 for 50…400 elements at Lp = 1; p(0, t) 1.76–1.77 at Lp = 100),
    so P1 is held to rates in (1.75, 2.15)."""
    ref = LaplaceReference(Lp)
    p_ex, e_ex = ref.p0(TIMES), ref.e0(TIMES)
    errs = []
    for n in (25, 50, 100):
        s = solve(named_scene("fig5", Lp=Lp, t_end=1.0), backend, n=n, rtol=1e-10)
        p, e = s.centre(TIMES)
        errs.append([np.max(np.abs(p - p_ex) / np.abs(p_ex)), np.max(np.abs(e - e_ex) / np.abs(e_ex))])
    errs = np.array(errs)
    rates = np.log2(errs[:-1] / errs[1:])
    if order == 2.0:
        assert np.all(rates > 1.75) and np.all(rates < 2.15), rates
    else:
        assert np.all(rates > order - 0.15), rates
        assert errs[-1].max() < 1e-5, errs


@pytest.mark.parametrize("Lp", [0.01, 0.1, 1.0, 10.0, 100.0, 1000.0])
def test_fem_t_ss_against_reference(Lp):
    ref = LaplaceReference(Lp).t_ss()
    s = solve(named_scene("fig5", Lp=Lp, t_end=min(5.0, 50.0 / Lp)), "fem", n=100)
    assert abs(s.t_ss() - ref) / ref < 1e-4


@pytest.mark.parametrize("gamma,edges,Lp", [(2.0, (), (1.0,)), (0.0, (), (3.0,)), (5.0, (0.2,), (10.0, 0.1)),
                                            ("inf", (0.2,), (10.0, 0.1))])
def test_fd_and_fem_agree_on_robin_and_layered_dynamics(gamma, edges, Lp):
    """No exact reference here: the two discretisations must agree, keep the
    hidden constraint, and relax to the exact steady state."""
    sc = named_scene("fig5").replace(gamma=float(gamma), edges=edges, Lp=Lp, t_end=30.0)
    a = solve(sc, "fem", n=100, rtol=1e-10)
    b = solve(sc, "fd", n=800, rtol=1e-10)
    t = np.array([1e-3, 1e-2, 0.1, 1.0])
    R = np.linspace(0.0, 1.0, 41)
    ea, eb = a.eval(R, t), b.eval(R, t)
    for k in ("p", "u"):
        scale = field_scale(ea[k], ea["p"])
        assert np.max(np.abs(ea[k] - eb[k])) / scale < 2e-4, k
    assert a.diagnostics["constraint_drift"] < 1e-9
    steady = ExactSmallStrain(sc.replace(regime="steady", t_end=None)).eval(R)
    late = a.eval(R, [30.0])
    assert np.max(np.abs(late["p"][0] - steady["p"])) < 1e-6 * max(1.0, np.max(np.abs(steady["p"])))


@pytest.mark.parametrize("Lp", [0.01, 1.0, 100.0])
def test_fd_fine_grid_meets_the_reference_to_1e_5(Lp):
    """The issue's bar at a fine setting: fd n = 3200 (about 1 s with the sparse form) is
    within 1e-5 of the Laplace reference in p(0, t) and e(0, t) for t ∈ [1e-3, 1]
    (measured ≤ 6e-6; second order, the worst point is p(0, 1e-3), where p is tiny)."""
    ref = LaplaceReference(Lp)
    t = np.logspace(-3, 0, 7)
    p, e = solve(named_scene("fig5", Lp=Lp, t_end=1.0), "fd", n=3200, rtol=1e-10).centre(t)
    assert np.max(np.abs(p / ref.p0(t) - 1)) < 1e-5
    assert np.max(np.abs(e / ref.e0(t) - 1)) < 1e-5


def _systems():
    from edema_verify.backends.fd_dynamic import MOLSystem
    from edema_verify.backends.fem_dynamic import FEMMOLSystem
    from edema_verify.grids import layer_grid
    layered = named_scene("fig5").replace(gamma=2.0, edges=(0.2,), Lp=(10.0, 0.1), t_end=1.0)
    for sc in (named_scene("fig5", Lp=3.0, t_end=1.0), layered):
        yield "fd", MOLSystem(sc, layer_grid(sc, 60))
        yield "fem", FEMMOLSystem(sc, layer_grid(sc, 30), 2)


@pytest.mark.parametrize("k", range(4))
def test_mass_form_is_sparse_and_integrates_like_the_dense_ode(k):
    """The bordered (p, c) form has O(n) nonzeros (banded blocks + one row + one column),
    and BDF with its mass matrix follows the same trajectory as BDF on the dense ODE
    ẏ = 𝓜⁻¹K y (the old elimination), both at rtol 1e-10."""
    from scipy.integrate import solve_ivp
    from edema_verify.mol import integrate
    name, sysm = list(_systems())[k]
    form = sysm.form
    m = form.mass.shape[0]
    assert form.mass.nnz + form.K.nnz <= 12 * m
    from edema_verify.mol import banded_lu, prepare
    _, mass, K, _ = prepare(form)
    for h in (1e-6, 1e-2, 1.0):     # the Newton matrix, factorised as integrate does: O(n) fill
        lu = banded_lu(mass - h * K)
        assert lu.L.nnz + lu.U.nnz <= 12 * m, (name, h, lu.L.nnz + lu.U.nnz)
    p0, pinf = sysm.consistent_start(), sysm.steady()
    tr = integrate(form, p0, pinf, 1.0, 1e-10, 1e-13)
    y_inf = form.state(pinf)
    J = np.linalg.solve(form.mass.toarray(), form.K.toarray())
    dense = solve_ivp(lambda t, d: J @ d, (0.0, 1.0), form.state(p0) - y_inf, method="BDF", jac=J,
                      rtol=1e-10, atol=1e-13, dense_output=True)
    t = np.array([1e-3, 1e-2, 0.1, 1.0])
    a, b = tr.sol(t), dense.sol(t)[:-1] + pinf[:, None]
    assert np.max(np.abs(a - b)) <= 1e-7 * np.max(np.abs(b)), name
    Y = tr.states(t)                  # the extra unknown c keeps its definition c = −wᵀp/V
    c_def = np.array([form.state(Y[:-1, j])[-1] for j in range(t.size)])
    assert np.max(np.abs(Y[-1] - c_def)) <= 1e-12 * np.max(np.abs(Y[:-1])), name


@pytest.mark.parametrize("k", [1, 3])
def test_fem_stiffness_in_difference_form_is_the_assembled_matrix(k):
    """FEMMOLSystem.apply (differences first) equals A p to rounding, and on a fine grid
    its rounding noise is far below the assembled product's eps·|p|/h² (what let BDF's
    step size collapse at 6·10⁴ P2 unknowns and rtol 1e-8)."""
    name, sysm = list(_systems())[k]
    fr = sysm.free
    x = sysm._locs[fr]
    p = np.cos(3 * x) + 2.0
    A = sysm.A[fr][:, fr]
    assert np.max(np.abs(sysm.apply(p) - A @ p)) <= 1e-13 * np.max(np.abs(A @ p)) * x.size
    from edema_verify.backends.fem_dynamic import FEMMOLSystem
    from edema_verify.grids import layer_grid
    from edema_verify.scene import named_scene
    sc = named_scene("fig5", t_end=1.0)
    fine = FEMMOLSystem(sc, layer_grid(sc, 20000), 2)
    fr = fine.free
    xf = fine._locs[fr]
    Af = fine.A[fr][:, fr]
    smooth, big = np.round(np.cos(3 * xf) * 2.0 ** 20) / 2.0 ** 20, 1e3 * np.ones(xf.size)
    # big + smooth is exact in binary; A (big + smooth) = A smooth − L big away from r = 1
    # (the stiffness kills constants): the assembled product's own rounding is
    # eps·1e3·r²/h there, the difference form's is eps·|p′|·r²
    ref = Af @ smooth - fine._reaction[fr][:, fr] @ big
    inner = xf < 0.9
    noise_diff = np.max(np.abs(fine.apply(big + smooth) - ref)[inner])
    noise_asm = np.max(np.abs(Af @ (big + smooth) - ref)[inner])
    assert noise_diff < 1e-2 * noise_asm, (noise_diff, noise_asm)


def test_step_size_collapse_fails_loudly():
    """A right-hand side noisier than rtol allows (as an assembled fine-grid stiffness
    is) makes BDF's steps collapse; integrate raises instead of grinding on."""
    from edema_verify.errors import ConvergenceError
    from edema_verify.mol import integrate
    name, sysm = list(_systems())[1]
    form = sysm.form
    rng = np.random.default_rng(1)
    A = sysm.A[sysm.free][:, sysm.free]
    form.apply = lambda p: A @ p * (1 + 1e-4 * rng.standard_normal(p.size))
    with pytest.raises(ConvergenceError, match="step size collapsed"):
        integrate(form, sysm.consistent_start(), sysm.steady(), 1.0, 1e-10, 1e-13)
