"""``edema-verify bench`` at tiny sizes (a dry run of the pipeline) and ``report --bench``; the peer
ratios in p and u against every quantity; SI units in a report of a scene given in SI."""
import json
import math
import os

import pytest

from edema_verify.cli import main

pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")


@pytest.fixture(scope="module")
def bench_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench") / "b"
    assert main(["bench", "--tiny", "--only", "scaling,work_precision", "--backend", "fd", "--out", str(out)]) == 0
    first = json.loads((out / "index.json").read_text())
    assert main(["bench", "--tiny", "--only", "stress", "--backend", "fd", "--out", str(out), "--json"]) == 0
    return out, first


def test_bench_writes_every_study_machine_readable_and_keeps_the_others(bench_dir):
    out, first = bench_dir
    index = json.loads((out / "index.json").read_text())
    assert set(index["studies"]) == {"scaling", "work_precision", "stress"}            # --only kept the others
    assert index["studies"]["scaling"] == first["studies"]["scaling"]                  # carried over unchanged
    assert index["machine"]["cores"] and index["versions"]["numpy"] and index["date"]
    for entry in index["studies"].values():
        assert entry["level"] == "tiny" and entry["backends"] == ["fd"]
        for f in entry["files"]:
            assert (out / f).exists() and os.path.getsize(out / f) > 0, f
    sc = json.loads((out / "scaling.json").read_text())
    assert "ru_maxrss" in sc["memory_method"] and "fresh worker" in sc["memory_method"]
    for r in sc["rows"]:
        assert r["time_s"] > 0 and r["memory_bytes"] >= 0 and r["unknowns"] > 0
    assert {(r["regime"], r["cells"]) for r in sc["rows"]} == {("steady", 100), ("dynamic", 100)}
    assert (out / "scaling.csv").read_text().splitlines()[0].startswith("backend,regime,cells,unknowns,time_s")
    wp = json.loads((out / "work_precision.json").read_text())
    assert set(wp["cases"]) == {"finite", "small"} and set(wp["cases"]["finite"]["peer_ratios"]) == {"p_u", "every"}
    st = json.loads((out / "stress.json").read_text())
    assert st["summary"]["fd"]["silent wrong"] == 0 and st["cases"] == len(st["rows"])
    assert not any(n.startswith(".bench-") for n in os.listdir(out.parent))            # nothing half-written


def test_bench_and_report_refuse_bad_arguments(tmp_path, capsys):
    assert main(["bench", "--only", "scaling,nope", "--out", str(tmp_path / "x")]) == 2
    assert "--only" in capsys.readouterr().err
    (tmp_path / "busy").mkdir()
    (tmp_path / "busy" / "mine.txt").write_text("keep")
    assert main(["bench", "--tiny", "--only", "scaling", "--backend", "fd", "--out", str(tmp_path / "busy")]) == 2
    assert "not empty" in capsys.readouterr().err and (tmp_path / "busy" / "mine.txt").exists()
    assert main(["report", "--bench", str(tmp_path / "none"), "--out", str(tmp_path / "r")]) == 2
    assert "index.json" in capsys.readouterr().err
    assert main(["report", "--bench", str(tmp_path / "none"), "--scene", "fig3", "--out", str(tmp_path / "r")]) == 2
    assert not (tmp_path / "r").exists()


def test_report_shows_the_bench_instead_of_recomputing(bench_dir, tmp_path):
    from concurrent.futures import ThreadPoolExecutor
    from edema_verify.report import build_report
    out, _ = bench_dir
    with ThreadPoolExecutor(2) as ex:
        s = build_report(str(tmp_path / "rep"), quick=True, backends=["fd"], executor=ex, bench=str(out),
                         sections=["work_precision", "certification", "scaling", "stress"])
    assert s["sections"] == ["work_precision", "certification", "scaling", "stress"]
    assert sum(s["section_times_s"].values()) < 15                                  # read, not recomputed
    md = (tmp_path / "rep" / "report.md").read_text()
    assert md.count(f"from bench run {out}") >= 4 and "tiny sizes" in md
    assert "memory [MB]" in md and "per unknown [bytes]" in md                      # the bench's memory column
    assert "p, u ≤ 1e-08" in md and "every ≤ 1e-11" in md
    data = json.loads((tmp_path / "rep" / "data.json").read_text())
    assert data["bench"] == str(out) and data["sections"]["work_precision"]["finite"]["peer_ratios"]["p_u"]


def test_peer_ratios_in_p_and_u_and_in_every_quantity():
    from edema_verify.benchmarks import PEER, all_peer_ratios
    row = lambda b, kind, t, p_u, other: {"backend": b, "kind": kind, "time_s": t, "error": max(p_u, other),
                                          "true": {"p": p_u, "u": p_u / 2, "strain_r": other}}
    rows = [row("a", "tol", 0.010, 1e-9, 1e-7), row("a", "tol", 0.030, 1e-10, 1e-9),
            row(PEER, "peer", 0.004, 1e-6, 1e-6), row(PEER, "peer", 0.020, 1e-9, 1e-9),
            row(PEER, "peer", 0.050, 1e-12, 1e-12)]
    r = all_peer_ratios(rows, targets=(1e-8, 1e-11))
    assert math.isclose(r["p_u"]["a"]["1e-08"]["ratio"], 0.010 / 0.020)   # its fastest row in p, u; the peer's best tol
    assert math.isclose(r["every"]["a"]["1e-08"]["ratio"], 0.030 / 0.020)  # every quantity needs its slower row
    assert r["p_u"]["a"]["1e-11"]["ratio"] is None and r["p_u"]["a"]["1e-11"]["peer_s"] == 0.050


def test_si_units_convert_in_one_place():
    from edema_verify.scenefile import Units, resolve_scene
    spec = resolve_scene("table2")
    u = Units(spec.scales)
    assert math.isclose(u.value("Lp_damaged", spec.scene.Lp[0]), 1e-7) and math.isclose(u.value("gamma", 1.0), 1e-10)
    assert math.isclose(u.value("R_damage", spec.scene.edges[0]), 2.0) and u.unit("R") == "mm"
    assert u.unit("t_ss", span=1.0) == "h" and u.unit("t_ss", span=1e-3) == "s"          # T = 1.07e5 s
    assert u.label("p", "p(0)") == "p(0) [Pa]" and u.label("J", "J") == "J" and u.unit("Lp") == "Pa⁻¹ s⁻¹"
    row = u.columns({"p": 0.5, "J": 1.1, "gamma": "inf", "max_compressive_stress_r_err": 1e-9})
    assert math.isclose(row["p_Pa"], 0.5 * spec.scales.pressure) and "J_1" not in row
    assert math.isinf(row["gamma_m_per_Pa_s"])
    assert math.isclose(row["max_compressive_stress_r_err_Pa"], 1e-9 * spec.scales.pressure)


def test_report_of_an_si_scene_reads_in_si(tmp_path):
    from concurrent.futures import ThreadPoolExecutor
    from edema_verify.report import build_report
    from edema_verify.scenefile import load_scene_file
    f = tmp_path / "tissue.toml"
    f.write_text('name = "tissue"\npreset = "table2"\n[si]\nH = 0.02\nR_damage = [0.004]\nGamma = 5e-11\n')
    with ThreadPoolExecutor(2) as ex:
        build_report(str(tmp_path / "rep"), quick=True, spec=load_scene_file(f), backends=["fd"], executor=ex,
                     sections=["profiles", "periphery"])
    md = (tmp_path / "rep" / "report.md").read_text()
    assert "Given in SI: H = 0.02 m" in md and "R in mm, pressure and stresses in Pa" in md
    assert "4 mm < R ≤ 20 mm" in md and "| max_compressive_stress_r |" in md and " Pa |" in md
    head = (tmp_path / "rep" / "profiles.csv").read_text().splitlines()[0].split(",")
    assert {"R", "p", "R_mm", "p_Pa", "compressive_stress_r_Pa"} <= set(head)         # dimensionless kept beside SI
    head = (tmp_path / "rep" / "periphery_gamma.csv").read_text().splitlines()[0].split(",")
    assert {"gamma", "gamma_m_per_Pa_s", "max_compressive_stress_r_Pa"} <= set(head)


@pytest.mark.slow
def test_bench_lesion_study_measures_axisym_per_level_and_runs_the_offset_map(tmp_path):
    out = tmp_path / "b"
    assert main(["bench", "--tiny", "--only", "lesion", "--out", str(out)]) == 0
    le = json.loads((out / "lesion.json").read_text())
    assert {(r["kinematics"], r["level"]) for r in le["rows"]} == {("small", 0), ("small", 1), ("finite", 0)}
    for r in le["rows"]:
        assert r["time_s"] > 0 and r["unknowns"] > 0 and r["memory_bytes"] >= 0 and r["backend"] == "axisym"
    small = sorted((r for r in le["rows"] if r["kinematics"] == "small"), key=lambda r: r["level"])
    assert small[1]["unknowns"] > 3 * small[0]["unknowns"] and small[0]["solver"] == {"p": "superlu", "u": "superlu"}
    om = le["offset_map"]["summary"]
    assert om["points"] == 2 and om["outcomes"]["ok"] == 2
    assert (out / "offset_map" / "map.csv").exists() and (out / "lesion.csv").exists()
