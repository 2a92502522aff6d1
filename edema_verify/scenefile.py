"""Scenes from TOML files and presets, and the SI units of their answers.

A scene file (read with the standard library's ``tomllib``) holds optional
top-level keys ``preset`` (``fig3``, ``fig5`` or ``table2``), ``name``,
``kinematics`` (``finite`` | ``small``) and ``regime`` (``steady`` | ``dynamic``),
and exactly one of two tables:

* ``[si]``: ``H`` [m], ``K`` [m² Pa⁻¹ s⁻¹], ``mu_s``, ``lam_s``, ``Y`` [Pa],
  ``Lp`` [Pa⁻¹ s⁻¹] (a number, or a list innermost layer first), ``R_damage`` [m]
  (a number or a list, one per interface), ``Gamma`` [m Pa⁻¹ s⁻¹] (``"inf"``
  allowed), ``t_end`` [s] (dynamic only); scaled by (3.1)–(3.4)
  (:func:`~edema_verify.scene.from_dimensional`);
* ``[dimensionless]``: the ``--set`` keys, plus ``Lp`` and ``R_damage`` as lists
  for any number of layers.

A file with one or more ``[[lesion]]`` tables states a lesion scene
(:class:`~edema_verify.lesions.LesionScene`: the unit ball, Lp̄ = the table's ``Lp``
outside every lesion). Each lesion has ``Lp``, ``radius`` (a sphere) or ``radii``
(semi-axes along x, y, z), and ``centre = [x, y, z]`` or ``d`` (centre (0, 0, d)); in
m and Pa⁻¹ s⁻¹ with ``[si]``, dimensionless with ``[dimensionless]`` (which then takes
``Y``, ``gamma``, ``lam``, ``mu``, ``Lp`` only), e.g.::

    kinematics = "small"
    [dimensionless]
    Lp = 0.1
    [[lesion]]
    d = 0.3
    radius = 0.2
    Lp = 10

A user's own mesh replaces the ball and its lesions: ``mesh = "brain.msh"`` (a gmsh file,
relative to the scene file; its coordinates in units of the length scale, so with
``[dimensionless]`` only) whose physical volumes are named in a ``[regions]`` table
(``name = Lp``; the first listed is the healthy tissue of the periphery maxima) and whose
physical surface ``outer`` carries u = 0 and the outflow; ``solve --mesh FILE`` puts
another mesh in its place.

Keys missing from the table come from the preset (``table2`` is the paper's
Table 2: H = 1 cm, K = 1e-12 m² Pa⁻¹ s⁻¹, μ_s = 216 Pa, λ_s = 505 Pa, Y = 1000 Pa,
Lp = 1e-7 (damaged) / 1e-9 (healthy) Pa⁻¹ s⁻¹ inside / outside R_damage = 2 mm;
Γ, unknown in the paper, set to K/H so that Γ̄ = 1; t_end = 3600 s). ``--set``
applies on top, to the dimensionless scene. Every error names the file, the key
and the expected unit.
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass
from typing import Optional

import numpy as np

from .errors import ValidationError
from .scene import SCENES, Scales, Scene, apply_settings, check_setting, from_dimensional

__all__ = ["SceneSpec", "resolve_scene", "load_scene_file", "PRESETS", "TABLE2", "Units", "SI_UNITS"]

SI_UNITS = {"H": "m", "K": "m^2 Pa^-1 s^-1", "mu_s": "Pa", "lam_s": "Pa", "Y": "Pa", "Lp": "Pa^-1 s^-1",
            "Gamma": "m Pa^-1 s^-1", "R_damage": "m", "t_end": "s"}
TABLE2 = {"H": 0.01, "K": 1e-12, "mu_s": 216.0, "lam_s": 505.0, "Y": 1000.0, "Lp": [1e-7, 1e-9],
          "R_damage": [0.002], "Gamma": 1e-10, "t_end": 3600.0}
PRESETS = ("fig3", "fig5", "table2")
_TOP = ("preset", "name", "kinematics", "regime", "si", "dimensionless", "lesion", "mesh", "regions")
_LESION_KEYS = ("centre", "d", "radius", "radii", "Lp", "name")
_LESION_DIMENSIONLESS = ("Y", "gamma", "lam", "mu", "Lp")


@dataclass
class SceneSpec:
    """A resolved scene: the dimensionless ``scene``, its SI ``scales`` (None when the scene
    was given dimensionless), a ``label`` for records and the ``si`` inputs, if any."""
    scene: "Scene | LesionScene"
    scales: Optional[Scales]
    label: str
    si: Optional[dict] = None


def _si_scene(si: dict, kinematics, regime, name, where):
    vals = {}
    for key, unit in SI_UNITS.items():
        if key not in si:
            continue
        raw = si[key]
        items = raw if isinstance(raw, list) else [raw]
        out = []
        for v in items:
            if isinstance(v, str) and v.strip().lower() in ("inf", "infinity") and key == "Gamma":
                out.append(math.inf)
                continue
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ValidationError(f"{where}: [si] {key} must be a number in {unit}, got {v!r}")
            out.append(float(v))
        if any(math.isnan(v) for v in out):
            raise ValidationError(f"{where}: [si] {key} must be a number in {unit}, got NaN")
        if key in ("Lp", "R_damage"):
            vals[key] = out
        elif len(out) != 1:
            raise ValidationError(f"{where}: [si] {key} must be a single number in {unit}, got a list")
        else:
            vals[key] = out[0]
    for key, test, what in (("H", lambda v: 0 < v < math.inf, "> 0"), ("K", lambda v: 0 < v < math.inf, "> 0"),
                            ("mu_s", lambda v: 0 < v < math.inf, "> 0"), ("lam_s", math.isfinite, "finite"),
                            ("Y", math.isfinite, "finite"), ("Gamma", lambda v: v >= 0, ">= 0 ('inf' allowed)"),
                            ("t_end", lambda v: 0 < v < math.inf, "> 0")):
        if key in vals and not test(vals[key]):
            raise ValidationError(f"{where}: [si] {key} must be {what} in {SI_UNITS[key]}, got {vals[key]!r}")
    missing = [k for k in ("H", "K", "mu_s", "lam_s", "Y", "Lp", "Gamma") if k not in vals]
    if missing:
        raise ValidationError(f"{where}: [si] needs {', '.join(f'{k} [{SI_UNITS[k]}]' for k in missing)}")
    for v in vals["Lp"]:
        if not (0 <= v < math.inf):
            raise ValidationError(f"{where}: [si] Lp must be >= 0 in {SI_UNITS['Lp']}, got {v!r}")
    H = vals["H"]
    for r in vals.get("R_damage", []):
        if not (0 < r < H):
            raise ValidationError(f"{where}: [si] R_damage must lie in (0, H = {H:g}) m, got {r!r}")
    if len(vals["Lp"]) != len(vals.get("R_damage", [])) + 1:
        raise ValidationError(f"{where}: [si] Lp needs one value per layer ({len(vals.get('R_damage', [])) + 1}, "
                              f"innermost first), got {len(vals['Lp'])}")
    t_end = vals.get("t_end") if regime == "dynamic" else None
    try:
        scene, scales = from_dimensional(H=H, K=vals["K"], mu_s=vals["mu_s"], lam_s=vals["lam_s"], Y=vals["Y"],
                                         Lp=tuple(vals["Lp"]), Gamma=vals["Gamma"],
                                         R_damage=tuple(vals.get("R_damage", ())), kinematics=kinematics,
                                         regime=regime, t_end=t_end, name=name)
    except ValidationError as exc:
        raise ValidationError(f"{where}: [si] {exc}") from None
    return scene, scales, vals


def _number(where, what, v, unit=""):
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise ValidationError(f"{where}: {what} must be a finite number{' in ' + unit if unit else ''}, got {v!r}")
    return float(v)


def _lesions(items, where, si: bool):
    """Lesion objects of the ``[[lesion]]`` tables (lengths in m and Lp in Pa⁻¹ s⁻¹ when ``si``)."""
    from .lesions import Lesion
    if not isinstance(items, list) or not items or not all(isinstance(t, dict) for t in items):
        raise ValidationError(f"{where}: lesion must be an array of tables ([[lesion]])")
    m, lp = (" m", SI_UNITS["Lp"]) if si else ("", "")
    out = []
    for i, t in enumerate(items):
        at = f"{where}: [[lesion]] {i}"
        bad = [k for k in t if k not in _LESION_KEYS]
        if bad:
            raise ValidationError(f"{at}: unknown key {bad[0]!r}; allowed: {', '.join(_LESION_KEYS)}")
        if ("centre" in t) == ("d" in t):
            raise ValidationError(f"{at}: give centre = [x, y, z] or d (centre (0, 0, d)), one of them")
        if "Lp" not in t:
            raise ValidationError(f"{at}: needs Lp{' [' + lp + ']' if si else ''}")
        if "centre" in t:
            c = t["centre"]
            if not isinstance(c, list) or len(c) != 3:
                raise ValidationError(f"{at}: centre must be a list of 3 numbers{m}, got {c!r}")
            centre = tuple(_number(at, "centre", v, m.strip()) for v in c)
        else:
            centre = (0.0, 0.0, _number(at, "d", t["d"], m.strip()))
        radius = radii = None
        if "radius" in t:
            radius = _number(at, "radius", t["radius"], m.strip())
        if "radii" in t:
            r = t["radii"]
            if not isinstance(r, list) or len(r) != 3:
                raise ValidationError(f"{at}: radii must be a list of 3 semi-axes{m}, got {r!r}")
            radii = tuple(_number(at, "radii", v, m.strip()) for v in r)
        try:
            out.append(Lesion(centre=centre, radius=radius, radii=radii, Lp=_number(at, "Lp", t["Lp"], lp),
                              name=str(t.get("name", f"lesion {i}"))))
        except ValidationError as exc:
            raise ValidationError(f"{at}: {exc}") from None
    return tuple(out)


def _lesion_file(data, where, name, settings) -> "SceneSpec":
    """The LesionScene of a scene file with ``[[lesion]]`` tables."""
    from .lesions import LesionScene, from_dimensional as lesion_from_dimensional
    if data.get("preset") not in (None, "table2"):
        raise ValidationError(f"{where}: a lesion scene takes preset = 'table2' or none, got {data['preset']!r}")
    kin = data.get("kinematics", "finite")
    regime = data.get("regime", "steady")
    if regime != "steady":
        raise ValidationError(f"{where}: lesion scenes are steady (regime = 'steady'), got {regime!r}")
    settings = dict(settings or {})
    bad = [k for k in settings if k not in _LESION_DIMENSIONLESS + ("kinematics",)]
    if bad:
        raise ValidationError(f"--set {bad[0]} does not apply to a lesion scene; allowed: "
                              f"{', '.join(_LESION_DIMENSIONLESS + ('kinematics',))}")
    if "kinematics" in settings:
        kin = check_setting("kinematics", settings.pop("kinematics"))
    if "si" in data or data.get("preset") == "table2":
        base = {k: v for k, v in TABLE2.items() if k not in ("Lp", "R_damage", "t_end")} \
            if data.get("preset") == "table2" else {}
        if data.get("preset") == "table2":
            base["Lp"] = TABLE2["Lp"][-1]
        si_in = data.get("si", {})
        bad = [k for k in si_in if k not in SI_UNITS or k in ("R_damage", "t_end")]
        if bad:
            raise ValidationError(f"{where}: [si] key {bad[0]!r} does not apply to a lesion scene; allowed: "
                                  + ", ".join(f"{k} [{SI_UNITS[k]}]" for k in ("H", "K", "mu_s", "lam_s", "Y",
                                                                                "Lp", "Gamma")))
        base.update(si_in)
        missing = [k for k in ("H", "K", "mu_s", "lam_s", "Y", "Lp", "Gamma") if k not in base]
        if missing:
            raise ValidationError(f"{where}: [si] needs {', '.join(f'{k} [{SI_UNITS[k]}]' for k in missing)}")
        vals = {}
        for k in ("H", "K", "mu_s", "lam_s", "Y", "Lp", "Gamma"):
            v = base[k]
            if k == "Gamma" and isinstance(v, str) and v.strip().lower() in ("inf", "infinity"):
                vals[k] = math.inf
                continue
            if k == "Lp" and isinstance(v, list):
                raise ValidationError(f"{where}: [si] Lp of a lesion scene is the tissue's, one number "
                                      f"in {SI_UNITS['Lp']} (each lesion carries its own)")
            if isinstance(v, bool) or not isinstance(v, (int, float)) or math.isnan(v):
                raise ValidationError(f"{where}: [si] {k} must be a number in {SI_UNITS[k]}, got {v!r}")
            vals[k] = float(v)
        lesions = _lesions(data["lesion"], where, si=True)
        try:
            scene, scales = lesion_from_dimensional(H=vals["H"], K=vals["K"], mu_s=vals["mu_s"],
                                                    lam_s=vals["lam_s"], Y=vals["Y"], Lp_tissue=vals["Lp"],
                                                    Gamma=vals["Gamma"], lesions=lesions, kinematics=kin,
                                                    name=name)
        except ValidationError as exc:
            raise ValidationError(f"{where}: {exc}") from None
        si = dict(vals, lesions=[{"centre": list(L.centre), "radius": L.radius, "radii": L.radii, "Lp": L.Lp}
                                 for L in lesions])
    else:
        table = dict(data.get("dimensionless", {}))
        bad = [k for k in table if k not in _LESION_DIMENSIONLESS]
        if bad:
            raise ValidationError(f"{where}: [dimensionless] key {bad[0]!r} does not apply to a lesion scene; "
                                  f"allowed: {', '.join(_LESION_DIMENSIONLESS)}")
        kw = {"Y": 1.0, "gamma": 1.0, "lam": 0.5, "mu": 0.25, "Lp": 0.1}
        try:
            kw.update({k: check_setting(k, v) for k, v in table.items()})
        except ValidationError as exc:
            raise ValidationError(f"{where}: [dimensionless] {exc}") from None
        lesions = _lesions(data["lesion"], where, si=False)
        try:
            scene = LesionScene(name=name, kinematics=kin, Lp_tissue=kw.pop("Lp"), lesions=lesions, **kw)
        except ValidationError as exc:
            raise ValidationError(f"{where}: {exc}") from None
        scales = si = None
    if settings:
        kw = {k: check_setting(k, v) for k, v in settings.items()}
        if "Lp" in kw:
            kw["Lp_tissue"] = kw.pop("Lp")
        try:
            scene = scene.replace(**kw)
        except ValidationError as exc:
            raise ValidationError(f"--set on {where}: {exc}") from None
    return SceneSpec(scene, scales, name, si)


def _mesh_file(data, where, name, settings) -> "SceneSpec":
    """The LesionScene of a scene file naming a user mesh (``mesh``, ``[regions]``)."""
    from .lesions import LesionScene
    for key in ("lesion", "si", "preset"):
        if key in data:
            raise ValidationError(f"{where}: a mesh scene (mesh = ..., [regions]) takes [dimensionless] and no "
                                  f"{'[[lesion]] tables' if key == 'lesion' else repr(key)} (its coordinates are "
                                  f"in units of the length scale)")
    if "regions" not in data or not isinstance(data["regions"], dict) or not data["regions"]:
        raise ValidationError(f"{where}: a mesh scene needs a [regions] table: name = Lp for every physical volume")
    mesh = data.get("mesh", "")
    if not isinstance(mesh, str):
        raise ValidationError(f"{where}: mesh must be a file name, got {mesh!r}")
    if mesh:
        mesh = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(where)), mesh))
    regions = tuple((str(k), _number(where, f"[regions] {k}", v)) for k, v in data["regions"].items())
    data = {k: v for k, v in data.items() if k not in ("mesh", "regions")}
    kin = data.get("kinematics", "finite")
    if data.get("regime", "steady") != "steady":
        raise ValidationError(f"{where}: mesh scenes are steady (regime = 'steady'), got {data['regime']!r}")
    table = dict(data.get("dimensionless", {}))
    bad = [k for k in table if k not in _LESION_DIMENSIONLESS or k == "Lp"]
    if bad:
        raise ValidationError(f"{where}: [dimensionless] key {bad[0]!r} does not apply to a mesh scene; allowed: "
                              f"Y, gamma, lam, mu (Lp comes from [regions])")
    settings = dict(settings or {})
    if "kinematics" in settings:
        kin = check_setting("kinematics", settings.pop("kinematics"))
    kw = {"Y": 1.0, "gamma": 1.0, "lam": 0.5, "mu": 0.25}
    try:
        kw.update({k: check_setting(k, v) for k, v in {**table, **settings}.items()})
    except ValidationError as exc:
        raise ValidationError(f"{where}: {exc}") from None
    try:
        scene = LesionScene(name=name, kinematics=kin, mesh=mesh or "(none given: --mesh FILE)", regions=regions, Lp_tissue=regions[0][1],
                            **kw)
    except ValidationError as exc:
        raise ValidationError(f"{where}: {exc}") from None
    return SceneSpec(scene, None, name, None)


def with_mesh(spec: "SceneSpec", path) -> "SceneSpec":
    """``spec`` with its mesh replaced by ``path`` (``--mesh``): the scene must name its regions."""
    if not getattr(spec.scene, "regions", ()):
        raise ValidationError("--mesh needs a scene file with a [regions] table (name = Lp for every physical "
                              "volume of the mesh)")
    if not os.path.isfile(path):
        raise ValidationError(f"--mesh {path}: no such file")
    import dataclasses
    return dataclasses.replace(spec, scene=spec.scene.replace(mesh=os.path.abspath(path)))


def _dimensionless_scene(base: dict, table: dict, where):
    kw = dict(base)
    settings = {}
    for key, v in table.items():
        if key in ("Lp", "R_damage") and isinstance(v, list):
            try:
                vals = [float(x) for x in v]
            except (TypeError, ValueError):
                raise ValidationError(f"{where}: [dimensionless] {key} must be a list of numbers, got {v!r}") from None
            if key == "Lp":
                kw["Lp"] = tuple(vals)
            else:
                kw["edges"] = tuple(vals)
            continue
        settings[key] = v
    if len(kw.get("Lp", ())) != len(kw.get("edges", ())) + 1:
        raise ValidationError(f"{where}: [dimensionless] Lp needs one value per layer "
                              f"({len(kw.get('edges', ())) + 1}, innermost first), got {len(kw.get('Lp', ()))}")
    try:
        kw = apply_settings(kw, settings)
    except ValidationError as exc:
        raise ValidationError(f"{where}: [dimensionless] {exc}") from None
    return kw


def load_scene_file(path, settings=None) -> SceneSpec:
    """The scene of a TOML scene file (module docstring), ``--set`` settings applied on top."""
    import tomllib
    where = os.fspath(path)
    try:
        with open(path, "rb") as fh:
            data = tomllib.load(fh)
    except FileNotFoundError:
        raise ValidationError(f"--scene-file {where}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ValidationError(f"--scene-file {where}: cannot read it ({exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ValidationError(f"{where}: not valid TOML ({exc})") from None
    except RecursionError:
        raise ValidationError(f"{where}: not valid TOML (nested too deeply)") from None
    bad = [k for k in data if k not in _TOP]
    if bad:
        raise ValidationError(f"{where}: unknown key {bad[0]!r}; allowed: {', '.join(_TOP)}")
    if "si" in data and "dimensionless" in data:
        raise ValidationError(f"{where}: give one of the tables [si] and [dimensionless], not both")
    preset = data.get("preset")
    if preset is not None and preset not in PRESETS:
        raise ValidationError(f"{where}: preset must be one of {', '.join(PRESETS)}, got {preset!r}")
    name = str(data.get("name", os.path.splitext(os.path.basename(where))[0]))
    if "mesh" in data or "regions" in data:
        return _mesh_file(data, where, name, settings)
    if "lesion" in data:
        for key, allowed in (("kinematics", ("finite", "small")),):
            if key in data and data[key] not in allowed:
                raise ValidationError(f"{where}: {key} must be {' or '.join(allowed)}, got {data[key]!r}")
        return _lesion_file(data, where, name, settings)
    for key, allowed in (("kinematics", ("finite", "small")), ("regime", ("steady", "dynamic"))):
        if key in data and data[key] not in allowed:
            raise ValidationError(f"{where}: {key} must be {' or '.join(allowed)}, got {data[key]!r}")
    for table in ("si", "dimensionless"):
        if table in data and not isinstance(data[table], dict):
            raise ValidationError(f"{where}: {table} must be a table ([{table}])")
    if "si" in data or preset == "table2":
        base = dict(TABLE2) if preset == "table2" else {}
        si_in = data.get("si", {})
        bad = [k for k in si_in if k not in SI_UNITS]
        if bad:
            raise ValidationError(f"{where}: [si] unknown key {bad[0]!r}; allowed: "
                                  + ", ".join(f"{k} [{u}]" for k, u in SI_UNITS.items()))
        base.update(si_in)
        kin = data.get("kinematics", "finite")
        regime = data.get("regime", "steady")
        if regime == "dynamic" and "t_end" not in base:
            raise ValidationError(f"{where}: a dynamic scene needs [si] t_end [s]")
        scene, scales, si = _si_scene(base, kin, regime, name, where)
        if settings:
            try:
                kw = apply_settings(_scene_kwargs(scene), settings)
                scene = Scene(**kw)
            except ValidationError as exc:
                raise ValidationError(f"--set on {where}: {exc}") from None
        return SceneSpec(scene, scales, name, si)
    base = dict(SCENES[preset]) if preset in SCENES else dict(SCENES["fig3"])
    base["name"] = name
    for key in ("kinematics", "regime"):
        if key in data:
            base[key] = data[key]
    kw = _dimensionless_scene(base, data.get("dimensionless", {}), where)
    try:
        kw = apply_settings(kw, settings or {})
        return SceneSpec(Scene(**kw), None, name)
    except ValidationError as exc:
        raise ValidationError(f"{where}: {exc}") from None


def _scene_kwargs(scene) -> dict:
    return dict(name=scene.name, kinematics=scene.kinematics, regime=scene.regime, edges=scene.edges,
                Lp=scene.Lp, Y=scene.Y, gamma=scene.gamma, lam=scene.lam, mu=scene.mu, t_end=scene.t_end)


def resolve_scene(name=None, scene_file=None, settings=None) -> SceneSpec:
    """The scene of ``--scene NAME`` (fig3, fig5, table2) or ``--scene-file FILE``, ``--set`` on top."""
    if (name is None) == (scene_file is None):
        raise ValidationError("give --scene NAME or --scene-file FILE (one of them)")
    if scene_file is not None:
        return load_scene_file(scene_file, settings)
    if name == "table2":
        scene, scales, si = _si_scene(dict(TABLE2), "finite", "steady", "table2", "preset table2")
        if settings:
            scene = Scene(**apply_settings(_scene_kwargs(scene), settings))
        return SceneSpec(scene, scales, "table2", si)
    if name not in SCENES:
        raise ValidationError(f"scene must be one of {', '.join(PRESETS)}, got {name!r}")
    return SceneSpec(Scene(**apply_settings(SCENES[name], settings or {})), None, name)


#: the physical dimension of every reported quantity and scene parameter that has one (anything else
#: is unitless: J, strains, stretches); scene parameters under their Scene and map names
_DIMENSION = {**dict.fromkeys(("R", "u", "f", "R_damage", "edges", "H", "rho", "z", "x", "y", "u_rho", "u_z", "u_x", "u_y",
                                "u_theta", "d", "a"), "length"),
              **dict.fromkeys(("p", "p0", "compressive_stress_r", "compressive_stress_t", "max_compressive_stress_r",
                               "max_compressive_stress_t", "Y", "lam", "mu", "principal_compressive_stress",
                               "max_compressive_stress"), "pressure"),
              **dict.fromkeys(("t", "t_ss", "t_end"), "time"), "outflow": "velocity",
              **dict.fromkeys(("Lp", "Lp_damaged", "Lp_healthy", "Lp_tissue", "Lp_lesion"), "permeability"), "gamma": "conductance",
              "fold": "pressure"}            # the map's Ȳ at a fold
#: per dimension: the SI unit; and the unit figures and tables show instead, with its size in SI units
_SI_UNIT = {"length": "m", "pressure": "Pa", "time": "s", "velocity": "m s^-1", "permeability": "Pa^-1 s^-1",
            "conductance": "m Pa^-1 s^-1"}
_SHOWN = {"length": ("mm", 1e-3)}
HOURS_FROM = 2 * 3600.0      # s: a time span from this long on is shown in hours


def _dimension(key):
    return _DIMENSION.get(key[:-4] if key.endswith("_err") else key)


class Units:
    """SI values of a scene given in SI units. ``--units si`` (:meth:`to_si`): p and stresses in
    Pa, lengths in m, times in s; strains, stretches and J are unitless; the outflow −K ∂p/∂R at
    R = H in m s⁻¹ (scale K P/H = H/T); ``--at`` is then taken in m and ``--times`` in s. The
    report (:meth:`shown`, :meth:`label`, :meth:`columns`) shows lengths in mm, pressures and
    stresses in Pa, times in s or h, and the scene's Lp and Γ in SI."""

    def __init__(self, scales: Scales):
        self.scales = scales

    def si(self, key):
        """(SI value of a dimensionless 1, SI unit) of a quantity or parameter (``<key>_err``: its
        error); None: unitless."""
        dim = _dimension(key)
        if dim is None:
            return None
        L, P, T = self.scales.length, self.scales.pressure, self.scales.time
        return {"length": L, "pressure": P, "time": T, "velocity": L / T, "permeability": 1.0 / (T * P),
                "conductance": L / (T * P)}[dim], _SI_UNIT[dim]

    def shown(self, key, span=None):
        """(factor, unit) a report shows ``key`` in (dimensionless × factor = the value in unit):
        lengths in mm, times in h when ``span`` (the largest dimensionless time shown) is ≥ 2 h,
        else s; None: unitless."""
        si = self.si(key)
        if si is None:
            return None
        factor, unit = si
        dim = _dimension(key)
        if dim in _SHOWN:
            unit, size = _SHOWN[dim]
            factor /= size
        elif dim == "time" and span is not None and span * factor >= HOURS_FROM:
            unit, factor = "h", factor / 3600.0
        return factor, unit

    def value(self, key, x, span=None):
        """``x`` (dimensionless; a number or an array) in the unit :meth:`shown` gives."""
        sh = self.shown(key, span)
        if sh is None or x is None:
            return x
        return np.asarray(x, dtype=float) * sh[0] if np.ndim(x) else float(x) * sh[0]

    def unit(self, key, span=None):
        """The unit :meth:`shown` gives, for display (``Pa⁻¹ s⁻¹``); "" when unitless."""
        sh = self.shown(key, span)
        return "" if sh is None else sh[1].replace("^-1", "⁻¹")

    def label(self, key, text, span=None):
        """An axis label or column head: ``text [unit]`` (``text`` alone when unitless)."""
        u = self.unit(key, span)
        return f"{text} [{u}]" if u else text

    def columns(self, row: dict, keys=None, span=None, like=None) -> dict:
        """``row`` with, beside each dimensional number (of ``keys``, default every key), its value
        in the shown unit as an extra column ``<key>_<unit>`` (e.g. ``p_Pa``, ``R_damage_mm``);
        ``like`` maps a column to the quantity it holds (e.g. ``{"fold_N32": "Y"}``)."""
        out = dict(row)
        like = like or {}
        for k, v in row.items():
            if isinstance(v, str) and v in ("inf", "-inf"):
                v = float(v)
            if (keys is not None and k not in keys) or isinstance(v, (bool, str, dict)) or v is None:
                continue
            q = like.get(k, k)
            sh = self.shown(q, span)
            if sh is not None:
                try:
                    out[f"{k}_{_slug(sh[1])}"] = self.value(q, v, span)
                except (TypeError, ValueError):
                    continue
        return out

    def points(self, at_m):
        return None if at_m is None else np.asarray(at_m, dtype=float) / self.scales.length

    def times(self, t_s):
        return None if t_s is None else np.asarray(t_s, dtype=float) / self.scales.time

    def to_si(self, rec: dict) -> dict:
        """A :func:`~edema_verify.jsonio.solution_record` in SI units, with ``units`` and ``scales``."""
        conv = lambda k, v: v if self.si(k) is None else np.asarray(v) * self.si(k)[0]
        out = dict(rec)
        out["at"] = {k: conv(k, v) for k, v in rec["at"].items()}
        if "periphery" in rec:
            out["periphery"] = {k: float(conv(k, v)) for k, v in rec["periphery"].items()}
        for k in ("outflow", "t", "t_ss"):
            if rec.get(k) is not None:
                out[k] = conv(k, rec[k])
        out["units"] = {k: (self.si(k) or (None, "1"))[1] for k in
                        ("R", "u", "f", "p", "compressive_stress_r", "compressive_stress_t", "t", "t_ss", "outflow",
                         "J", "strain_r", "strain_t", "max_stretch_r", "max_stretch_t",
                         *(k for k in rec["at"] if k != "R"), *rec.get("periphery", {}))}
        if "periphery_at" in rec:
            out["periphery_at"] = {k: conv("R", v) for k, v in rec["periphery_at"].items()}
        L, P, T = self.scales.length, self.scales.pressure, self.scales.time
        out["scales"] = {"length": L, "pressure": P, "time": T}
        return out


def _slug(unit):
    """A column-name suffix for a unit: ``Pa^-1 s^-1`` → ``per_Pa_s``, ``m s^-1`` → ``m_per_s``."""
    plain = [u for u in unit.split() if not u.endswith("^-1")]
    inverse = [u[:-3] for u in unit.split() if u.endswith("^-1")]
    return "_".join(plain + (["per"] + inverse if inverse else []))
