"""Tetrahedral meshes of the ball with lesions and of user meshes: nesting, surfaces, volumes, and
one test per kind of bad mesh (each a ValidationError naming what is wrong, never a solver crash)."""
import math

import numpy as np
import pytest

from edema_verify.errors import Unsupported, ValidationError
from edema_verify.lesions import Lesion, LesionScene

pytest.importorskip("gmsh")
pytest.importorskip("meshio")

from edema_verify import meshing3d as M  # noqa: E402

SPHERE = Lesion(centre=(0.0, 0.0, 0.4), radius=0.2, Lp=10.0, name="lesion")
ELLIPSOID = Lesion(centre=(0.1, 0.0, -0.35), radii=(0.25, 0.15, 0.3), Lp=5.0, name="oval")


def exact_volumes(lesions):
    v = [4.0 / 3.0 * math.pi * float(np.prod(L.semi_axes)) for L in lesions]
    return np.array([4.0 / 3.0 * math.pi - sum(v)] + v)


def test_ball_mesh_levels_are_nested_conforming_and_on_their_surfaces():
    les = (SPHERE, ELLIPSOID)
    m0, m1 = (M.ball_mesh(les, 2, lev) for lev in range(2))
    for m in (m0, m1):
        st = m._cache["checked"]
        assert st["surface_offset"] <= 1e-12 and st["min_quality"] > 0.02
        assert set(st["regions"]) == {"tissue", "lesion", "oval"}
    assert np.array_equal(m1.p[:, :m0.nv], m0.p)                      # nested: old vertices kept
    assert m1.nel == 8 * m0.nel and np.array_equal(np.sort(m1.region), np.sort(np.repeat(m0.region, 8)))
    e0, e1 = (np.max(np.abs(m.volumes() - exact_volumes(les))) for m in (m0, m1))
    assert e1 < e0 / 8                                                # quadratic geometry: volume error O(h^4)
    for tag, L in ((1, SPHERE), (2, ELLIPSOID)):                      # conforming: interface faces on the surface
        f = m1.facets_tagged(tag)
        P = m1.p[:, np.unique(m1.topo.facets[:, f])].T
        assert f.size > 0 and np.max(np.abs(L.level(P) - 1.0)) < 1e-12


def test_point_location_on_curved_elements():
    m = M.ball_mesh((SPHERE,), 2, 1)
    rng = np.random.default_rng(0)
    e = rng.integers(0, m.nel, 400)
    r = rng.dirichlet([1, 1, 1, 1], 400).T[1:]
    N, _ = M.p2_tet_shape(r)
    P = np.einsum("dne,ne->ed", m.nodes()[:, :, e], N)
    e2, r2 = M.locate(m, P)
    N2, _ = M.p2_tet_shape(r2)
    np.testing.assert_allclose(np.einsum("dne,ne->ed", m.nodes()[:, :, e2], N2), P, atol=1e-12)


def test_missing_gmsh_names_the_extra(monkeypatch):
    import builtins
    real = builtins.__import__

    def fake(name, *a, **k):
        if name in ("gmsh", "meshio"):
            raise ImportError("no " + name)
        return real(name, *a, **k)
    monkeypatch.setattr(builtins, "__import__", fake)
    with pytest.raises(Unsupported, match=r"pip install edema-verify\[mesh\]"):
        M.coarse_ball_mesh((SPHERE,), 2)
    with pytest.raises(Unsupported, match=r"pip install edema-verify\[mesh\]"):
        M.load_msh("whatever.msh")


# ---- user meshes ------------------------------------------------------------------------
@pytest.fixture(scope="module")
def msh(tmp_path_factory):
    path = tmp_path_factory.mktemp("msh") / "ball.msh"
    M.write_ball_msh(str(path), (SPHERE,), n=2)
    return str(path)


def user_scene(path, regions=(("tissue", 0.1), ("lesion", 10.0))):
    return LesionScene(kinematics="small", mesh=path, regions=regions)


def _copy(m, **kw):
    d = dict(p=m.p, t=m.t, mid=m.mid, region=m.region, region_names=m.region_names, surfaces={}, curved=False,
             outer_facets=m.outer_facets)
    d.update(kw)
    return M.TetMesh(**d)


def test_user_mesh_loads_with_its_groups(msh):
    m = M.load_msh(msh, ("tissue", "lesion"))
    st = m.check(known_regions={"tissue", "lesion"})
    assert st["regions"]["lesion"] > 0 and st["regions"]["tissue"] > 0
    assert m.facets_tagged(0).size == np.sum(m.topo.f2t[1] < 0)
    assert not m.curved and m.refined().check()["elements"] == 8 * m.nel


def test_bad_mesh_region_without_lp(msh):
    with pytest.raises(ValidationError, match="region 'lesion' of the mesh has no Lp"):
        M.mesh_for(user_scene(msh, regions=(("tissue", 0.1),)), 0)


def test_bad_mesh_inverted_element(msh):
    m = M.load_msh(msh, ("tissue", "lesion"))
    t = m.t.copy()
    t[[0, 1], 7] = t[[1, 0], 7]                   # element 7 turned inside out
    with pytest.raises(M.MeshValidationError, match=r"element 7 is inverted"):
        _copy(m, t=t).check()


def test_bad_mesh_degenerate_element(msh):
    m = M.load_msh(msh, ("tissue", "lesion"))
    p = m.p.copy()
    i, j, k, l = m.t[:, 11]
    p[:, l] = p[:, i] + 0.3 * (p[:, j] - p[:, i]) + 0.3 * (p[:, k] - p[:, i]) + 1e-6   # flattened into a face
    with pytest.raises(M.MeshValidationError, match=r"element \d+ is (degenerate|inverted)"):
        _copy(m, p=p).check()


def test_bad_mesh_untagged_element(msh):
    m = M.load_msh(msh, ("tissue", "lesion"))
    region = m.region.copy()
    region[5] = -1
    with pytest.raises(M.MeshValidationError, match="element 5 is not tagged"):
        _copy(m, region=region).check()


def test_bad_mesh_open_boundary(tmp_path):
    path = str(tmp_path / "open.msh")
    M.write_ball_msh(path, (SPHERE,), n=2, drop_outer_faces=3)
    with pytest.raises(M.MeshValidationError, match="open boundary: boundary face .* not tagged 'outer'"):
        M.mesh_for(user_scene(path), 0)


def test_bad_mesh_hole_is_an_open_boundary(msh):
    m = M.load_msh(msh, ("tissue", "lesion"))
    inner = int(np.argmin(np.linalg.norm(m.p[:, m.t].mean(axis=1) - np.array([[0.0], [0.5], [-0.2]]), axis=0)))
    keep = np.setdiff1d(np.arange(m.nel), [inner])
    with pytest.raises(M.MeshValidationError, match="open boundary"):
        _copy(m, t=m.t[:, keep], region=m.region[keep]).check()


def test_bad_mesh_without_outer_group(tmp_path, msh):
    import meshio
    mm = meshio.read(msh)
    mm.field_data = {k: v for k, v in mm.field_data.items() if k != "outer"}
    path = str(tmp_path / "noouter.msh")
    meshio.write(path, mm, file_format="gmsh22")
    with pytest.raises(M.MeshValidationError, match="no physical surface named 'outer'"):
        M.load_msh(path)


def test_bad_mesh_file_missing():
    with pytest.raises(ValidationError, match="does not exist"):
        M.load_msh("/nonexistent/ball.msh")
