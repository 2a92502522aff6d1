"""``edema-verify references --out DIR``: the certified benchmark set as data (in the manner of
the NAFEMS benchmark tables): reference values at stated points with error bars.

* ``named/``: fig3 (finite and small strain, Γ̄ = 0.01 … 100 and ∞) and table2, steady:
  every ``at`` field at the stated R, the periphery maxima and the outflow;
  fig5 (Lp̄ = 0.01, 1, 100): p(0, t), e(0, t) at stated t and t_ss (Laplace-space exact);
* ``stiff/``: the quick stiff/extreme grid;
* ``manufactured/``: each case's exact fields at the stated points, and its forcing as
  code to paste into another solver (C, Octave/Matlab, Python; sympy printers, common
  subexpressions shared) and as LaTeX;
* ``offcentre/``: one lesion of radius 0.2 at distance d = 0, 0.3, 0.6 from the centre, Γ̄ = 1 and ∞
  (small strain, exact series of :mod:`edema_verify.exact_offcentre`): p, u_ρ, u_z and every derived
  field at a few dozen points (ρ, z) inside the lesion, across its surface and in the tissue, the
  periphery maxima (with their points) and the outflow, each with its certified error bar; JSON
  (the shape of ``solve --json`` on a lesion scene) and CSV (``rho, z`` and ``_err`` columns, the
  scene in comment lines) that a 3-D code can read and ``edema-verify check`` grades;
* ``offcentre_finite/``: the same lesion in finite strain (d = 0, 0.3, 0.6, Γ̄ = 1; quick: d = 0.3),
  from the certified ``axisym`` backend (P2, Richardson on nested levels, tol
  :data:`FINITE_TOL`; quick :data:`FINITE_TOL_QUICK`): the quantities it certifies (p, u, f, J,
  strains, stretches and compressive stresses along e_r, e_θ; the periphery maxima with their
  points; the outflow), each with its certified error bar. u_ρ, u_z and the principal fields at
  points are left out: no estimate covers them.

Every value file is JSON (and CSV beside it); error bars are absolute (the certified
relative estimate times the quantity's scale). ``index.json`` lists every file.
"""
from __future__ import annotations

import csv
import json
import math
import os

import numpy as np

__all__ = ["write_references", "forcing_code", "POINTS"]

POINTS = np.array([0.0, 0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 1.0])


def _steady_entry(scene, label, points):
    from ..api import solve
    from ..errors import ConvergenceError
    from ..jsonio import jsonable
    from ..quantities import AT_KEYS, steady_quantities
    try:
        sol = solve(scene, "spectral", tol=1e-10)
        source = "spectral, tol 1e-10"
    except ConvergenceError:
        sol = solve(scene, "fem", tol=1e-9)
        source = "fem P2, tol 1e-9"
    if scene.kinematics == "small" and not scene.forced:
        from ..exact import ExactSmallStrain
        ex = ExactSmallStrain(scene)
        exact = ex.solution()
        P = np.unique(np.concatenate([points, np.linspace(0, 1, 2001)]))
        q = steady_quantities(exact, P)
        F = exact.fields(points)
        unc = ex.uncertainty(P, floor=1e-13)
        bars = {k: unc[k] * q.scales[k] for k in q.scales}
        source, per, out = "closed form", exact.periphery(), exact.outflow()
    else:
        q = steady_quantities(sol, np.unique(np.concatenate([points, np.linspace(0, 1, 2001)])))
        F = sol.fields(points)
        est = sol.error_estimate
        bars = {k: est[k] * q.scales[k] for k in q.scales if k in est}
        per, out = sol.periphery(), sol.outflow()
    return jsonable({"name": label, "scene": scene.params(), "source": source, "R": points,
                     "fields": {k: np.asarray(F[k]) for k in AT_KEYS},
                     "error_bars": {k: bars[k] for k in AT_KEYS},
                     "periphery": per, "periphery_error_bars": {k: bars[k] for k in per},
                     "outflow": out, "outflow_error_bar": bars["outflow"]})


def forcing_code(case) -> dict:
    """The forcing of a manufactured case as functions of R (and L_p where it enters) in C,
    Octave/Matlab and Python, and as LaTeX (sympy printers, common subexpressions shared).
    Where an expression is 0/0 at R = 0 (the 2/R terms), the code returns its limit there."""
    import sympy as sp
    from ..manufactured import symbolic
    sc = case.scene
    q, b, _ = symbolic.forcing_expressions(case.u, case.p, sc.kinematics, sc.lam, sc.mu, sc.Y)
    out = {}
    for name, expr in (("mass_source_q", q), ("body_force_b", b), ("u_exact", case.u), ("p_exact", case.p)):
        expr = sp.nsimplify(expr, rational=False)
        args = sorted((str(x) for x in expr.free_symbols), key=lambda a: (a != "R", a)) or ["R"]
        subs, (red,) = sp.cse([expr])
        c_body = "".join(f"    double {s} = {sp.ccode(v)};\n" for s, v in subs)
        m_body = "".join(f"  {s} = {sp.octave_code(v)};\n" for s, v in subs)
        p_body = "".join(f"    {s} = {sp.pycode(v)}\n" for s, v in subs)
        c_head = m_tail = p_head = ""
        R = next((x for x in expr.free_symbols if x.name == "R"), None)
        if R is not None and not expr.subs(R, 0).is_finite:
            # the 2/R terms are 0/0 at the centre: return their limit there (the regular value)
            lim = sp.limit(expr, R, 0)
            c_head = f"    if (R == 0.0)\n        return {sp.ccode(lim)};\n"
            m_tail = f"  centre = (R == 0);\n  lim = {sp.octave_code(lim)} + 0*R;\n  out(centre) = lim(centre);\n"
            p_head = f"    if R == 0:\n        return {sp.pycode(lim)}\n"
        out[name] = {
            "args": args,
            "c": f"double {name}({', '.join('double ' + a for a in args)})\n{{\n{c_head}{c_body}    return {sp.ccode(red)};\n}}",
            "octave": f"function out = {name}({', '.join(args)})\n{m_body}  out = {sp.octave_code(red)};\n{m_tail}end",
            "python": f"def {name}({', '.join(args)}):\n{p_head}{p_body}    return {sp.pycode(red)}",
            "latex": sp.latex(expr)}
    return out


#: first lines of each forcing file: what the functions need
PREAMBLE = {"c": "#include <math.h>\n", "octave": "1;  % a script file of functions\n", "python": "import math\n",
            "latex": ""}


def _write(path_noext, entry, files, root):
    with open(path_noext + ".json", "w") as fh:
        json.dump(entry, fh)
    with open(path_noext + ".csv", "w", newline="") as fh:
        w = csv.writer(fh)
        fields = list(entry["fields"])
        w.writerow(["R"] + fields + [f"{k}_err" for k in fields])
        for i, R in enumerate(entry["R"]):
            w.writerow([R] + [entry["fields"][k][i] for k in fields] + [entry["error_bars"][k] for k in fields])
    files += [os.path.relpath(path_noext + ext, root) for ext in (".json", ".csv")]


#: the off-centre benchmark scenes: a = 0.2, Lp̄ 10 in the lesion, 0.1 in the tissue (the paper's values)
OFFCENTRE = dict(a=0.2, Lp_lesion=10.0, Lp_tissue=0.1, Y=1.0, lam=0.5, mu=0.25)
OFFCENTRE_D = (0.0, 0.3, 0.6)
OFFCENTRE_GAMMA = (1.0, math.inf)
#: the fields of the off-centre set, in file order
OFFCENTRE_FIELDS = ("p", "u_rho", "u_z", "u", "u_theta", "f", "J", "strain_r", "strain_t", "stretch_r", "stretch_t",
                    "compressive_stress_r", "compressive_stress_t", "principal_stretch",
                    "principal_compressive_stress")


def offcentre_points(a, d) -> np.ndarray:
    """(ρ, z) points of the off-centre set: inside the lesion, across its surface (0.9a, a, 1.1a on five
    rays from its centre), in the tissue, on the axis and on the outer sphere."""
    pts = [(0.0, d), (0.0, d + 0.5 * a), (0.0, d - 0.5 * a), (0.5 * a, d), (0.35 * a, d + 0.35 * a)]
    for t in (0.0, math.pi / 4, math.pi / 2, 3 * math.pi / 4, math.pi):
        for s in (0.9, 1.0, 1.1):
            pts.append((s * a * math.sin(t), d + s * a * math.cos(t)))
    pts += [(0.0, 0.0), (0.5, 0.0), (0.3, 0.5), (0.7, 0.3), (0.3, -0.6), (0.6, -0.6), (0.0, -0.9), (0.0, 0.9),
            (0.9, 0.0), (1.0, 0.0), (0.0, 1.0), (0.0, -1.0), (math.sqrt(0.5), math.sqrt(0.5))]
    P = np.round(np.array(pts), 15)
    P[:, 0] = np.abs(P[:, 0])
    P = P[np.hypot(P[:, 0], P[:, 1]) <= 1.0 + 1e-15]
    _, keep = np.unique(np.round(P, 12), axis=0, return_index=True)
    return P[np.sort(keep)]


def offcentre_entry(d, gamma, tol=1e-12):
    """One off-centre benchmark (small strain, one lesion of radius a at (0, 0, d)): the exact values at
    :func:`offcentre_points` with absolute error bars from the reference's certified tail
    (:func:`edema_verify.conformance.lesion.reference_bars`), the periphery maxima over the tissue with
    their points and bars (the field's bar + the last improvement of the pattern search), and the
    outflow per unit solid angle with its bar."""
    from ..jsonio import jsonable
    from ..lesions import LesionScene
    from .lesion import ExactLesion
    o = OFFCENTRE
    sc = LesionScene.off_centre(a=o["a"], d=d, Lp_lesion=o["Lp_lesion"], Lp_tissue=o["Lp_tissue"], Y=o["Y"],
                                gamma=gamma, lam=o["lam"], mu=o["mu"], kinematics="small",
                                name=f"offcentre d={d:g} gamma={'inf' if math.isinf(gamma) else f'{gamma:g}'}")
    ref = ExactLesion(sc, tol=tol)
    P = offcentre_points(o["a"], d)
    X = np.stack([P[:, 0], 0 * P[:, 0], P[:, 1]], -1)
    F = ref.fields(X)
    per, where = ref.periphery(), ref.periphery_locations()
    bars = ref.bars
    ex = ref.ex
    g = "inf" if math.isinf(gamma) else f"{gamma:g}"
    return sc, jsonable({
        "name": f"offcentre_d_{d:g}_gamma_{g}", "params": sc.params(),
        "source": f"exact off-centre series (ExactOffCentre, tol {tol:g}, degrees {ex.degrees}, certified tail "
                  f"{ex.error_estimate['relative']:.1e} relative to the field scales {ex.scales})",
        "at": {"rho": P[:, 0], "z": P[:, 1], **{k: np.asarray(F[k]) for k in OFFCENTRE_FIELDS}},
        "error_bars": {k: bars[k] for k in OFFCENTRE_FIELDS},
        "periphery": per, "periphery_at": {k: [float(where[k][0]), float(where[k][2])] for k in per},
        "periphery_error_bars": {k: bars[k] + ref.search_error.get(k, 0.0) for k in per},
        "outflow": ref.outflow(), "outflow_error_bar": bars["outflow"],
        "note": "dimensionless (MODEL.md); points (rho, z) in the meridian plane phi = 0, u_rho and u_z the "
                "cylindrical components; u, u_theta, strains, stretches and compressive stresses along e_r, "
                "e_theta about the ball's centre (docs/model-lesions.md); periphery maxima over the tissue "
                "outside the lesion, periphery_at their (rho, z); outflow per unit solid angle; error bars "
                "absolute"})


def _write_offcentre(path_noext, sc, entry, files, root, fields=OFFCENTRE_FIELDS,
                     title="one off-centre lesion, exact small-strain series"):
    with open(path_noext + ".json", "w") as fh:
        json.dump(entry, fh)
    L = sc.lesions[0]
    with open(path_noext + ".csv", "w", newline="") as fh:
        fh.write(f"# edema-verify reference: {title}\n"
                 "# (dimensionless; error bars absolute, in the _err columns)\n")
        for k, v in (("kinematics", sc.kinematics), ("a", L.radius), ("d", L.centre[2]), ("Lp_lesion", L.Lp),
                     ("Lp_tissue", sc.Lp_tissue), ("Y", sc.Y), ("gamma", "inf" if math.isinf(sc.gamma) else sc.gamma),
                     ("lam", sc.lam), ("mu", sc.mu)):
            fh.write(f"# {k} = {v!r}\n" if not isinstance(v, str) else f"# {k} = {v}\n")
        w = csv.writer(fh)
        at = entry["at"]
        w.writerow(["rho", "z"] + list(fields) + [f"{k}_err" for k in fields])
        for i in range(len(at["rho"])):
            w.writerow([repr(float(at["rho"][i])), repr(float(at["z"][i]))] +
                       [repr(float(at[k][i])) for k in fields] +
                       [repr(float(entry["error_bars"][k])) for k in fields])
    files += [os.path.relpath(path_noext + ext, root) for ext in (".json", ".csv")]


def write_offcentre(directory, quick=False, log=None, root=None) -> list:
    """The off-centre benchmark set into ``directory`` (a = 0.2; d = 0, 0.3, 0.6; Γ̄ = 1, ∞; quick: d = 0.3
    alone): per scene a JSON (the shape of ``solve --json`` on a lesion scene, plus error bars) and a
    CSV (rho, z, fields, <field>_err; the scene in comment lines), both gradable by ``edema-verify
    check``. Returns the files written, relative to ``root`` (default: ``directory``)."""
    root = directory if root is None else root
    os.makedirs(directory, exist_ok=True)
    files = []
    for d in ((0.3,) if quick else OFFCENTRE_D):
        for g in OFFCENTRE_GAMMA:
            sc, entry = offcentre_entry(d, g)
            if log:
                log(f"references: {entry['name']}")
            _write_offcentre(os.path.join(directory, entry["name"]), sc, entry, files, root)
    return files


#: finite-strain off-centre set: d values, Γ̄, tolerance of the certified axisym solve (quick: d = 0.3 at the
#: quick tolerance); the fields it certifies at points (stretches are 1 + strains, so they share their bars)
FINITE_D = (0.0, 0.3, 0.6)
FINITE_GAMMA = 1.0
FINITE_TOL, FINITE_TOL_QUICK = 3e-3, 1e-2
FINITE_FIELDS = ("p", "u", "f", "J", "strain_r", "strain_t", "stretch_r", "stretch_t",
                 "compressive_stress_r", "compressive_stress_t")
_BAR_OF = {"stretch_r": "strain_r", "stretch_t": "strain_t"}


def offcentre_finite_entry(d, gamma=FINITE_GAMMA, tol=FINITE_TOL, backend="axisym"):
    """One finite-strain off-centre benchmark: the certified ``backend`` answer at ``tol`` at
    :func:`offcentre_points`, with absolute error bars (the certified relative estimate of each
    quantity × its scale), the periphery maxima with their points and bars, and the outflow."""
    from ..api import solve
    from ..jsonio import jsonable
    from ..lesions import LesionScene
    from ..quantities import probe, steady_quantities
    o = OFFCENTRE
    g = "inf" if math.isinf(gamma) else f"{gamma:g}"
    sc = LesionScene.off_centre(a=o["a"], d=d, Lp_lesion=o["Lp_lesion"], Lp_tissue=o["Lp_tissue"], Y=o["Y"],
                                gamma=gamma, lam=o["lam"], mu=o["mu"], kinematics="finite",
                                name=f"offcentre finite d={d:g} gamma={g}")
    sol = solve(sc, backend, tol=tol)
    est, scales = sol.error_estimate, steady_quantities(sol, probe(sol)).scales
    bar = lambda k: float(est[_BAR_OF.get(k, k)] * scales[_BAR_OF.get(k, k)])
    P = offcentre_points(o["a"], d)
    F = sol.fields(np.stack([P[:, 0], 0 * P[:, 0], P[:, 1]], -1))
    per, where = sol.periphery(), sol.periphery_locations()
    return sc, jsonable({
        "name": f"offcentre_finite_d_{d:g}_gamma_{g}", "params": sc.params(),
        "source": f"{backend} backend, certified --tol {tol:g} (estimate {est['relative']:.1e} relative; "
                  f"{est['method']}); resolution {sol.resolution}",
        "at": {"rho": P[:, 0], "z": P[:, 1], **{k: np.asarray(F[k]) for k in FINITE_FIELDS}},
        "error_bars": {k: bar(k) for k in FINITE_FIELDS},
        "periphery": per, "periphery_at": {k: [float(v[0]), float(v[-1])] for k, v in where.items()},
        "periphery_error_bars": {k: bar(k) for k in per},
        "outflow": sol.outflow(), "outflow_error_bar": bar("outflow"),
        "wall_time_s": sol.wall_time,
        "note": "finite strain, dimensionless (MODEL.md); points (rho, z) in the meridian plane phi = 0 of the "
                "reference configuration; u, strains, stretches and compressive stresses along e_r, e_theta "
                "about the ball's centre (docs/model-lesions.md); periphery maxima over the tissue outside the "
                "lesion, periphery_at their (rho, z); outflow per unit solid angle; error bars absolute, from "
                "the certified estimate (not an exact series): u_rho, u_z and the principal fields at points "
                "are left out, no estimate covers them"})


def write_offcentre_finite(directory, quick=False, log=None, root=None) -> list:
    """The finite-strain off-centre set into ``directory`` (JSON and CSV per scene, as
    :func:`write_offcentre`); returns the files written, relative to ``root``."""
    root = directory if root is None else root
    os.makedirs(directory, exist_ok=True)
    files = []
    for d in ((0.3,) if quick else FINITE_D):
        if log:
            log(f"references: offcentre finite d={d:g} (axisym --tol {FINITE_TOL_QUICK if quick else FINITE_TOL:g})")
        sc, entry = offcentre_finite_entry(d, tol=FINITE_TOL_QUICK if quick else FINITE_TOL)
        _write_offcentre(os.path.join(directory, entry["name"]), sc, entry, files, root, fields=FINITE_FIELDS,
                         title="one off-centre lesion, finite strain, certified axisym answer")
    return files


def write_references(out, quick=False, log=None):
    """Write the benchmark set into ``out`` (atomically); returns the list of files."""
    from ..errors import ConvergenceError
    from ..exact import LaplaceReference
    from ..jsonio import jsonable
    from ..manufactured import cases
    from ..output import atomic_directory
    from ..scene import named_scene
    from ..scenefile import resolve_scene
    from ..stress import _scene, stress_cases
    files = []
    with atomic_directory(out, prefix=".references-") as tmp:
        for d in ("named", "stiff", "manufactured"):
            os.makedirs(os.path.join(tmp, d))
        named = [(f"fig3_{k}_gamma_{g}", named_scene("fig3", kinematics=k, gamma=g))
                 for k in ("finite", "small") for g in ("0.01", "0.1", "1", "10", "100", "inf")]
        named.append(("table2", resolve_scene("table2").scene))
        for label, sc in (named[::3] if quick else named):
            if log:
                log(f"references: {label}")
            pts = np.unique(np.concatenate([POINTS, sc.bounds]))
            _write(os.path.join(tmp, "named", label), _steady_entry(sc, label, pts), files, tmp)
        for Lp in ((1.0,) if quick else (0.01, 1.0, 100.0)):
            ref = LaplaceReference(Lp)
            t = np.array([1e-3, 1e-2, 0.1, 0.5, 1.0, 2.0])
            entry = jsonable({"name": f"fig5_Lp_{Lp:g}", "scene": named_scene("fig5", Lp=Lp).params(),
                              "source": "Laplace-space exact (Talbot inversion, 30 digits)", "t": t,
                              "p0": ref.p0(t), "e0": ref.e0(t), "t_ss": ref.t_ss(),
                              "error_bars": {"p0": 1e-12, "e0": 1e-12, "t_ss": 1e-10}})
            path = os.path.join(tmp, "named", f"fig5_Lp_{Lp:g}.json")
            with open(path, "w") as fh:
                json.dump(entry, fh)
            files.append(os.path.relpath(path, tmp))
        for i, case in enumerate(stress_cases(quick=True)[:: 4 if quick else 1]):
            sc = _scene(case)
            label = f"stiff_{i:03d}"
            if log and i % 10 == 0:
                log(f"references: stiff case {i}")
            try:
                entry = _steady_entry(sc, label, np.unique(np.concatenate([POINTS, sc.bounds])))
            except ConvergenceError as exc:
                entry = jsonable({"name": label, "scene": sc.params(), "source": None,
                                  "note": f"no certified reference: {exc}"})
                with open(os.path.join(tmp, "stiff", label + ".json"), "w") as fh:
                    json.dump(entry, fh)
                files.append(f"stiff/{label}.json")
                continue
            _write(os.path.join(tmp, "stiff", label), entry, files, tmp)
        for name in cases.names():
            c = cases.case(name)
            if log:
                log(f"references: manufactured {name}")
            e = c.exact(POINTS)
            entry = jsonable({"name": name, "scene": c.scene.params(), "boundary": {"u_outer": c.scene.terms.u_outer,
                              "p_outer": c.scene.terms.p_outer}, "R": POINTS,
                              "fields": {"u": e["u"], "p": e["p"], "du": e["du"], "dp": e["dp"]},
                              "error_bars": {k: 0.0 for k in ("u", "p", "du", "dp")},
                              "source": "manufactured (exact by construction)"})
            _write(os.path.join(tmp, "manufactured", name), entry, files, tmp)
            code = forcing_code(c)
            for lang, ext in (("c", "c"), ("octave", "m"), ("python", "py"), ("latex", "tex")):
                path = os.path.join(tmp, "manufactured", f"{name}_forcing.{ext}")
                with open(path, "w") as fh:
                    fh.write(PREAMBLE[lang] + ("\n" if PREAMBLE[lang] else ""))
                    for k, v in code.items():
                        fh.write(("% " if ext in ("m", "tex") else "# " if ext == "py" else "// ") + k + "\n")
                        fh.write(v[lang] + "\n\n")
                files.append(os.path.relpath(path, tmp))
        files += write_offcentre(os.path.join(tmp, "offcentre"), quick=quick, log=log, root=tmp)
        files += write_offcentre_finite(os.path.join(tmp, "offcentre_finite"), quick=quick, log=log, root=tmp)
        with open(os.path.join(tmp, "index.json"), "w") as fh:
            json.dump({"files": sorted(files), "format": "edema-verify-references/1",
                       "note": "error bars are absolute; fields are dimensionless (MODEL.md)"}, fh, indent=1)
        files.append("index.json")
    return sorted(files)
