"""The conformance kit on the axisymmetric geometry: axisym passes the named checks that apply (against
the exact off-centre reference and, at d = 0, on rays against spectral), the ones that do not apply say
why, broken copies (tests/broken_axisym.py) are each caught by a named check, and a radial backend's
kit is what it was. Then result files at points (ρ, z) / (x, y, z) and the off-centre benchmark set."""
import json
import math
import os
import sys

import numpy as np
import pytest

pytest.importorskip("gmsh")
pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")

HERE = os.path.dirname(__file__)


@pytest.fixture(scope="module", autouse=True)
def tests_on_path():
    sys.path.insert(0, HERE)
    yield
    sys.path.remove(HERE)


def run(spec, check):
    from edema_verify.api import get_backend
    from edema_verify.conformance import run_check
    return run_check(get_backend(spec), check)


# ---- the kit learns the geometry -------------------------------------------------------------------
def test_a_radial_backend_runs_the_radial_checks_unchanged():
    """A backend serving pairs is graded by the very radial functions (the dispatcher calls them as
    they are), so its kit line cannot change."""
    from edema_verify.api import get_backend
    from edema_verify.conformance import checks, lesion
    fd = get_backend("fd")
    assert lesion.geometries(fd) == {"radial"}
    for name, fn in checks.CHECKS.items():
        assert fn.__wrapped__ is getattr(checks, name) and fn.__name__ == name
    a = run("fd", "rejects_bad_input")
    assert a.status == "passed" and a.reason == checks.rejects_bad_input(fd)


def test_axisym_passes_the_checks_that_apply_and_says_why_the_others_do_not():
    got = {c: run("axisym", c) for c in ("rejects_bad_input", "honours_serves", "exact_small_strain",
                                          "agrees_with_spectral", "dynamic_convergence", "dynamic_against_laplace",
                                          "stiff_sweep")}
    for c in ("rejects_bad_input", "honours_serves", "exact_small_strain", "agrees_with_spectral"):
        assert got[c].status == "passed", (c, got[c])
    assert "within its estimate of the exact solution" in got["exact_small_strain"].reason
    assert "solved 2, refused the other 10 of 12" in got["honours_serves"].reason
    for c in ("dynamic_convergence", "dynamic_against_laplace", "stiff_sweep"):
        assert got[c].status == "skipped" and got[c].reason.startswith("not applicable: "), (c, got[c])
    assert "steady" in got["dynamic_convergence"].reason and "radial" in got["stiff_sweep"].reason


BROKEN = [("RobinSignFlipped", "exact_small_strain", "p off the exact off-centre solution"),
          ("LesionLpIgnored", "agrees_with_spectral", "p differs from spectral"),
          ("PressureOffset", "exact_small_strain", "outflow off the exact off-centre solution"),
          ("HoopStrainDropped", "exact_small_strain", "J off the exact off-centre solution")]


@pytest.mark.parametrize("cls, check, words", BROKEN)
def test_broken_copies_are_caught_by_a_named_check(cls, check, words):
    r = run(f"broken_axisym:{cls}", check)
    assert r.status == "failed" and words in r.reason, (cls, r)


def test_a_broken_finite_strain_plug_in_fails_by_name():
    """A plug-in that serves finite-strain lesion scenes only, with the neo-Hookean μ̄ doubled, fails
    agrees_with_spectral at d = 0 by name (the honest copy passing the whole kit:
    test_finite_strain_plug_in_kit_line, slow)."""
    r = run("broken_axisym:FiniteShearDoubled", "agrees_with_spectral")
    assert r.status == "failed" and "differs from spectral" in r.reason and "finite" in r.reason, r


@pytest.mark.slow
def test_finite_strain_plug_in_kit_line(capsys):
    """The quick kit on finite-strain-only copies (measured ~65 s and ~40 s): the honest one PASS with
    exact_small_strain not applicable (no small-strain scene served); μ̄ doubled FAIL by
    agrees_with_spectral and manufactured_convergence (p L² order 0: the error stays at 4.7e-4)."""
    from edema_verify.conformance import check_backend
    rep = check_backend("broken_axisym:FiniteOnly")
    print(rep.table())
    assert rep.ok and rep.counts()["passed"] == 5, rep.table()
    na = {r.name: r.reason for r in rep.results if r.status == "skipped"}
    assert "serves no steady small-strain axisymmetric scene" in na["exact_small_strain"], na
    rep = check_backend("broken_axisym:FiniteShearDoubled")
    print(rep.table())
    assert not rep.ok and {r.name for r in rep.results if r.status == "failed"} == \
        {"agrees_with_spectral", "manufactured_convergence"}, rep.table()


@pytest.mark.slow
def test_axisym_kit_line_passes_and_broken_copies_fail_it(capsys):
    """The whole quick kit: axisym (P2 and P1) PASS; every broken copy FAIL by named checks (measured:
    ~45 s for axisym)."""
    from edema_verify.conformance import CHECKS, check_backend
    rep = check_backend("axisym")
    print(rep.table())
    assert rep.ok, rep.table()
    assert rep.counts() == {"passed": 6, "failed": 0, "skipped": 3, "xfail": 0, "xpass": 0}, rep.table()
    assert rep.summary_line().endswith("9 checks, 6 passed, 0 failed, 3 skipped, 0 expected failures -> PASS")
    # P1: agrees_with_spectral left out: axisym-p1's --tol 5e-2 at d = 0 refines past level 5 (> 5 min)
    rep = check_backend("axisym-p1", checks=[c for c in CHECKS if c != "agrees_with_spectral"])
    print(rep.table())
    assert rep.ok and rep.counts()["passed"] == 5, rep.table()
    expected = {"PressureOffset": {"exact_small_strain", "manufactured_convergence", "properties",
                                   "agrees_with_spectral"},
                "HoopStrainDropped": {"exact_small_strain", "agrees_with_spectral"},
                "LesionLpIgnored": {"exact_small_strain", "manufactured_convergence", "properties",
                                    "agrees_with_spectral"}}
    for cls, names in expected.items():
        rep = check_backend(f"broken_axisym:{cls}")
        print(rep.table())
        assert not rep.ok and {r.name for r in rep.results if r.status == "failed"} == names, rep.table()


@pytest.mark.convergence
def test_manufactured_convergence_and_properties_pass_on_axisym():
    for c in ("manufactured_convergence", "properties"):
        r = run("axisym", c)
        assert r.status == "passed", r
    r = run("broken_axisym:PressureOffset", "manufactured_convergence")
    assert r.status == "failed" and "asymptotic refinements" in r.reason, r


# ---- result files at points (ρ, z) / (x, y, z) ---------------------------------------------------------
def _record(tmp_path, name="rec.json", **kw):
    """A lesion record as ``solve --json`` writes it (axisym P2, tol 1e-2), at default points."""
    from edema_verify.backends.axisym import AxisymBackend
    from edema_verify.conformance.lesion import off_centre
    from edema_verify.lesion_records import lesion_record
    sc = off_centre("small", **kw)
    sol = AxisymBackend(2).solve(sc, tol=1e-2)
    rec = lesion_record(sol, "offcentre", "axisym")
    path = tmp_path / name
    path.write_text(json.dumps(rec))
    return path, rec, sol


def test_a_lesion_record_is_graded_against_the_exact_reference(tmp_path, capsys):
    from edema_verify.cli import main
    from edema_verify.conformance.resultfiles import grade
    path, rec, sol = _record(tmp_path)
    g = grade(str(path), tol=1e-2)
    assert g["passed"], g["failing"]
    assert "exact off-centre" in g["reference"]
    fields = {r["field"] for r in g["rows"]}
    assert {"p", "u_rho", "u_z", "J", "strain_r", "max_stretch_r", "max_compressive_stress", "outflow"} <= fields
    est = sol.error_estimate
    alias = {"stretch_r": "strain_r", "stretch_t": "strain_t", "u_rho": "u", "u_z": "u", "u_theta": "u"}
    for r in g["rows"]:                       # every error within the backend's own estimate (else its max)
        assert r["error"] <= est.get(alias.get(r["field"], r["field"]), est["relative"]) + 1e-10, r
        assert r["reference_error"] < 1e-10
    assert set(g["rows"][0]["at"]) == {"rho", "z"}
    # a tighter tol fails, naming the field and the point; the CLI exits 1
    g = grade(str(path), tol=1e-7)
    assert not g["passed"] and any(" at (rho, z) = (" in f for f in g["failing"])
    assert main(["check", str(path), "--tol", "1e-7"]) == 1
    assert "FAIL" in capsys.readouterr().out
    # p off by 1e-3 at one point: caught there
    bad = json.loads(path.read_text())
    bad["at"]["p"][5] += 1e-3
    (tmp_path / "bad.json").write_text(json.dumps(bad))
    g = grade(str(tmp_path / "bad.json"), tol=1e-3)
    row = next(r for r in g["rows"] if r["field"] == "p")
    assert not g["passed"] and row["at"] == {"rho": rec["at"]["rho"][5], "z": rec["at"]["z"][5]}


def test_csv_at_cartesian_points_is_graded(tmp_path):
    """A CSV with x, y, z columns and the scene in comment lines (a 3-D code's output): exact values pass,
    values rotated about the axis are still the same field, a perturbed u_x fails."""
    from edema_verify.conformance.lesion import exact_lesion, off_centre
    from edema_verify.conformance.resultfiles import grade
    sc = off_centre("small", a=0.2, d=0.3, gamma=math.inf)
    ref = exact_lesion(sc)
    rng = np.random.default_rng(3)
    X = rng.normal(size=(40, 3))
    X *= rng.uniform(0, 0.99, (40, 1)) / np.linalg.norm(X, axis=1)[:, None]
    e = ref.ex.eval_cartesian(X)
    F = ref.fields(X)
    head = ("# kinematics = small\n# a = 0.2\n# d = 0.3\n# Lp_lesion = 10\n# Lp_tissue = 0.1\n# gamma = inf\n"
            "# written by a 3-D code\nx,y,z,p,u_x,u_y,u_z,J,strain_t\n")

    def write(name, ux):
        cols = zip(X[:, 0], X[:, 1], X[:, 2], F["p"], ux, e["u"][:, 1], e["u"][:, 2], F["J"], F["strain_t"])
        rows = "".join(",".join(repr(float(v)) for v in row) + "\n" for row in cols)
        (tmp_path / name).write_text(head + rows)
        return grade(str(tmp_path / name), tol=1e-9)
    g = write("ok.csv", e["u"][:, 0])
    assert g["passed"] and max(r["error"] for r in g["rows"]) < 1e-12 and set(g["rows"][0]["at"]) == {"x", "y", "z"}
    g = write("bad.csv", e["u"][:, 0] * (1 + 1e-4))
    assert not g["passed"] and g["failing"][0].startswith("u_x at (x, y, z) = (")


BAD_POINTS = [("0.1,0.2\n-0.1,0.3\n", "line 9: column rho: ρ = -0.1 < 0"),
              ("0.1,0.2\n0.9,0.6\n", "line 9: point (rho, z) = (0.9, 0.6) outside the unit ball"),
              ("0.1,0.2\nnan,0.3\n", "line 9: NaN in column rho"),
              ("0.1,0.2\n0.2,inf\n", "line 9: inf in column z")]


@pytest.mark.parametrize("rows, words", BAD_POINTS)
def test_bad_coordinates_are_refused_naming_the_column(tmp_path, rows, words):
    from edema_verify.conformance.resultfiles import Malformed, grade
    f = tmp_path / "pts.csv"
    body = "".join(r.split(",")[0] + "," + r.split(",")[1].strip() + ",0.5\n" for r in rows.splitlines())
    f.write_text("# kinematics = small\n# a = 0.2\n# d = 0.3\n# Lp_lesion = 10\n# Lp_tissue = 0.1\n# gamma = 1\n"
                 "rho,z,p\n" + body)
    with pytest.raises(Malformed, match=words.replace("(", r"\(").replace(")", r"\)")):
        grade(str(f))


def test_bad_json_coordinates_and_unknown_fields_are_refused(tmp_path):
    from edema_verify.conformance.resultfiles import Malformed, grade
    from edema_verify.conformance.lesion import off_centre
    params = off_centre("small").params()
    cases = [({"rho": [0.1, -0.2], "z": [0.0, 0.1], "p": [0.5, 0.5]}, "at row 1: column rho: ρ = -0.2 < 0"),
             ({"rho": [0.1, 0.2], "z": [0.0, 1.5], "p": [0.5, 0.5]}, "at row 1: point (rho, z) = (0.2, 1.5) outside"),
             ({"rho": [0.1, 0.2], "z": [0.0, None], "p": [0.5, 0.5]}, "at.z must be a list of numbers"),
             ({"rho": [0.1, 0.2], "z": [0.0, 0.1], "pressure": [0.5, 0.5]}, "unknown field 'pressure'"),
             ({"rho": [0.1, 0.2], "z": [0.0], "p": [0.5, 0.5]}, "differ in length")]
    for at, words in cases:
        f = tmp_path / "r.json"
        f.write_text(json.dumps({"params": params, "at": at}))
        with pytest.raises(Malformed, match=words.replace("(", r"\(").replace(")", r"\)")):
            grade(str(f))


def test_finite_strain_below_its_reference_and_off_axis_files_are_not_gradable(tmp_path, capsys):
    from edema_verify.cli import main
    from edema_verify.conformance.lesionfiles import NotGradable
    from edema_verify.conformance.lesion import off_centre
    from edema_verify.conformance.resultfiles import grade
    f = tmp_path / "fin.json"
    f.write_text(json.dumps({"params": off_centre("finite").params(), "at": {"rho": [0.1], "z": [0.2], "p": [0.5]}}))
    with pytest.raises(NotGradable, match=r"finite-strain lesion scene: the reference is the suite's axisym answer "
                                          r"certified at tol/4, which grades --tol >= 0.01 \(got --tol 1e-06\)"):
        grade(str(f))
    assert main(["check", str(f)]) == 2
    err = capsys.readouterr().err
    assert "grades --tol >= 0.01" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    p3 = {"kinematics": "small", "Lp_tissue": 0.1, "lesions": [{"centre": [0.3, 0.0, 0.0], "radius": 0.2, "Lp": 5.0}]}
    f.write_text(json.dumps({"params": p3, "at": {"x": [0.1], "y": [0.0], "z": [0.2], "p": [0.5]}}))
    with pytest.raises(NotGradable, match="geometry '3d': not gradable"):
        grade(str(f))


def test_a_finite_strain_file_is_graded_against_the_certified_axisym_answer(tmp_path):
    """A finite-strain record (axisym at a fixed coarse level, as a user's solver would write it) passes
    check --tol 4e-2 (reference: axisym certified at 1e-2) in the certified fields; p shifted by 5 % of
    its scale fails naming p; the columns no estimate covers are listed, not graded."""
    from edema_verify.api import get_backend
    from edema_verify.conformance.lesionfiles import FINITE_GRADED
    from edema_verify.conformance.lesion import off_centre
    from edema_verify.conformance.resultfiles import grade
    from edema_verify.lesion_records import lesion_record
    sc = off_centre("finite", a=0.2, d=0.3, L1=10.0, L2=0.1, gamma=1.0)
    rec = lesion_record(get_backend("axisym").solve(sc, n=4, level=1), "t", "axisym")
    (tmp_path / "fin.json").write_text(json.dumps(rec))
    g = grade(str(tmp_path / "fin.json"), tol=4e-2)
    assert g["passed"], g["failing"]
    graded = {r["field"] for r in g["rows"]}
    assert graded >= set(FINITE_GRADED) - {"stretch_r", "stretch_t"} and "outflow" in graded, graded
    assert "axisym (P2) certified at tol 0.01" in g["reference"] and all(r["reference_error"] <= 1e-2 for r in g["rows"])
    assert {"u_rho", "u_z"} <= set(g["not_graded"]) and "not graded" in g["note"]
    rec["at"]["p"] = [v + 0.05 * max(map(abs, rec["at"]["p"])) for v in rec["at"]["p"]]
    (tmp_path / "bad.json").write_text(json.dumps(rec))
    g = grade(str(tmp_path / "bad.json"), tol=4e-2)
    assert not g["passed"] and g["failing"][0].startswith("p at (rho, z)"), g["failing"]


# ---- the off-centre benchmark set ------------------------------------------------------------------------
def test_offcentre_benchmark_set_is_graded_pass_and_a_perturbed_copy_fails(tmp_path):
    from edema_verify.conformance.references import OFFCENTRE_FIELDS, write_offcentre
    from edema_verify.conformance.resultfiles import grade
    files = write_offcentre(str(tmp_path), quick=True)
    assert sorted(files) == ["offcentre_d_0.3_gamma_1.csv", "offcentre_d_0.3_gamma_1.json",
                             "offcentre_d_0.3_gamma_inf.csv", "offcentre_d_0.3_gamma_inf.json"]
    for f in files:
        g = grade(str(tmp_path / f), tol=1e-10)
        assert g["passed"], (f, g["failing"])
        assert {r["field"] for r in g["rows"]} >= set(OFFCENTRE_FIELDS) - {"u_theta"}
    e = json.loads((tmp_path / "offcentre_d_0.3_gamma_inf.json").read_text())
    P = np.stack([e["at"]["rho"], e["at"]["z"]], -1)
    a, d = 0.2, 0.3
    dist = np.hypot(P[:, 0], P[:, 1] - d)
    assert np.sum(dist < 0.95 * a) >= 5 and np.sum(np.abs(dist - a) < 1e-12) >= 5 and np.sum(dist > 1.05 * a) >= 15
    assert len(P) >= 30 and e["params"]["geometry"] == "axisymmetric" and e["params"]["gamma"] == "inf"
    for k in OFFCENTRE_FIELDS:
        assert 0 < e["error_bars"][k] < 1e-10, k
    assert set(e["periphery"]) == set(e["periphery_error_bars"]) and e["outflow_error_bar"] < 1e-10
    assert all(v < 1e-9 for v in e["periphery_error_bars"].values())
    # Γ̄ = ∞: p = 0 on the outer sphere, to its bar
    on = np.abs(np.hypot(P[:, 0], P[:, 1]) - 1) < 1e-12
    assert on.sum() >= 3 and np.max(np.abs(np.array(e["at"]["p"])[on])) <= e["error_bars"]["p"]
    # perturbed copies fail: one CSV value by 1e-6 relative, the JSON outflow by 1e-6
    text = (tmp_path / "offcentre_d_0.3_gamma_1.csv").read_text().splitlines()
    i = next(j for j, line in enumerate(text) if line and not line.startswith("#") and not line.startswith("rho")) + 7
    cells = text[i].split(",")
    cells[2] = repr(float(cells[2]) * (1 + 1e-6))
    text[i] = ",".join(cells)
    (tmp_path / "bad.csv").write_text("\n".join(text) + "\n")
    g = grade(str(tmp_path / "bad.csv"), tol=1e-10)
    assert not g["passed"] and g["failing"][0].startswith("p at (rho, z) = (")
    e["outflow"] *= 1 + 1e-6
    (tmp_path / "bad.json").write_text(json.dumps(e))
    g = grade(str(tmp_path / "bad.json"), tol=1e-10)
    assert not g["passed"] and g["failing"] == [f"outflow (error {next(r['error'] for r in g['rows'] if r['field'] == 'outflow'):.2e} > tol 1e-10)"]


@pytest.mark.slow
def test_references_verb_writes_the_offcentre_set_beside_the_radial_one(tmp_path):
    from edema_verify.cli import main
    out = tmp_path / "refs"
    assert main(["references", "--out", str(out), "--quick", "--json"]) == 0
    idx = json.loads((out / "index.json").read_text())
    off = [f for f in idx["files"] if f.startswith("offcentre/")]
    assert len(off) == 4 and any(f.startswith("named/") for f in idx["files"])
    for f in off:
        assert main(["check", str(out / f), "--tol", "1e-10"]) == 0, f
