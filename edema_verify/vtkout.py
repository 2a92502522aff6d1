"""Output people look at: ParaView files (VTU/XDMF through meshio) and PNG slices of a 3-D answer.

* :func:`write_vtu` — the answer's mesh (10-node tetrahedra for P2, in VTK's node order, which is
  scikit-fem's; 4-node for P1) with every field as point data: ``p``, the vector ``u``, and every
  derived quantity of :func:`edema_verify.physics3d.derived` (J, strains, stretches, stresses,
  compressive stresses along e_r, e_θ, e_φ, the principal stretch and compressive stress; the
  radial displacement u·e_r as ``u_radial``), plus the region tag as cell data. The format follows
  the suffix: ``.vtu``; ``.xdmf`` (the XML file and its ``.h5`` heavy data beside it, as ParaView
  reads them; meshio's XDMF writer needs h5py); anything else meshio writes. meshio and h5py are
  optional dependencies (``pip install edema-verify[mesh]``), imported here only.
* :func:`slice_png` — fields on a plane (e.g. through the lesion centres), sampled on a grid inside
  the ball and drawn with matplotlib, lesion outlines in white, the healthy-tissue maxima marked.

Every file is written to a temporary sibling and renamed into place (:func:`atomic_file`; the
XDMF pair in a temporary sibling folder, the ``.h5`` moved before the ``.xdmf`` that names it), so
nothing half-written is left on disk.
"""
from __future__ import annotations

import contextlib
import os
import shutil
import tempfile

import numpy as np

from .errors import Unsupported, ValidationError

__all__ = ["atomic_file", "atomic_pair", "point_fields", "write_vtu", "read_vtu", "slice_png", "plane_grid"]


@contextlib.contextmanager
def atomic_file(path, suffix=None):
    """A temporary file name next to ``path`` (same suffix, so writers that dispatch on it work);
    renamed onto ``path`` when the block ends without an exception, removed otherwise."""
    path = os.path.abspath(os.fspath(path))
    parent = os.path.dirname(path)
    os.makedirs(parent, exist_ok=True)
    suffix = os.path.splitext(path)[1] if suffix is None else suffix
    fd, tmp = tempfile.mkstemp(prefix=".edema-", suffix=suffix, dir=parent)
    os.close(fd)
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, 0o666 & ~umask)            # mkstemp's 0600 would outlive the rename
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def _meshio():
    try:
        import meshio
    except ImportError:
        raise Unsupported("writing ParaView files needs meshio: pip install edema-verify[mesh]") from None
    return meshio


def point_fields(sol) -> tuple:
    """(points (nd, 3), cells (nel, 10 or 4), point data) of a 3-D answer: p and u at its scalar dofs,
    and every derived quantity from the element gradients at each node averaged over the elements
    that share it (a nodal recovery for viewing only; the reported values come from the elements)."""
    from .meshing3d import REF_NODES, REF_VERTS
    sy = sol.system
    nl = sy.nloc
    ref = (REF_NODES if nl == 10 else REF_VERTS).T                      # (3, nl)
    nel = sy.nel
    acc, count = None, np.bincount(sy.dofs.ravel(), minlength=sy.nd).astype(float)
    for a in range(0, nel, 8192):
        el = np.arange(a, min(a + 8192, nel))
        F, _ = sol._fields_ref(np.repeat(el, nl), np.tile(ref, el.size))
        idx = sy.dofs[:, el].T.ravel()
        if acc is None:
            acc = {k: np.zeros(sy.nd) for k in F}
        for k, v in F.items():
            acc[k] += np.bincount(idx, np.asarray(v, dtype=float).ravel(), minlength=sy.nd)
    data = {k: v / np.maximum(count, 1.0) for k, v in acc.items()}
    data["u_radial"] = data.pop("u")
    data["p"] = np.asarray(sol.xp, dtype=float).copy()
    data["u"] = np.asarray(sol.xu, dtype=float).reshape(-1, 3).copy()
    return sy.doflocs.T.copy(), sy.dofs.T.copy(), data


def write_vtu(sol, path) -> str:
    """The answer as a ParaView file (module docstring); the format follows the suffix of ``path``.
    Returns the absolute path."""
    meshio = _meshio()
    pts, cells, data = point_fields(sol)
    kind = "tetra10" if cells.shape[1] == 10 else "tetra"
    region = np.asarray(sol.mesh.region, dtype=np.int32)
    m = meshio.Mesh(pts, [(kind, cells.astype(np.int64))], point_data=data, cell_data={"region": [region]},
                    field_data={nm: np.array([i, 3]) for i, nm in enumerate(sol.mesh.region_names)})
    if str(path).lower().endswith((".xdmf", ".xmf")):
        try:
            import h5py  # noqa: F401
        except ImportError:
            raise Unsupported("XDMF output needs h5py (pip install edema-verify[mesh]); write .vtu instead") from None
        with atomic_pair(path, ".h5") as tmp:
            m.write(tmp)                       # meshio: tmp and tmp with suffix .h5 (named in the XML)
        return os.path.abspath(path)
    with atomic_file(path) as tmp:
        m.write(tmp)
    return os.path.abspath(path)


@contextlib.contextmanager
def atomic_pair(path, companion):
    """A file name with ``path``'s own name in a temporary sibling folder; when the block ends
    without an exception, the companion (same stem, suffix ``companion``) and then the file are
    renamed into place; the folder is removed either way."""
    path = os.path.abspath(os.fspath(path))
    parent = os.path.dirname(path)
    os.makedirs(parent, exist_ok=True)
    tmpdir = tempfile.mkdtemp(prefix=".edema-", dir=parent)
    try:
        tmp = os.path.join(tmpdir, os.path.basename(path))
        yield tmp
        side = os.path.splitext(tmp)[0] + companion
        if os.path.exists(side):
            os.replace(side, os.path.splitext(path)[0] + companion)
        os.replace(tmp, path)
    finally:
        shutil.rmtree(tmpdir, ignore_errors=True)


def read_vtu(path):
    """meshio's Mesh of a written file (for checks)."""
    return _meshio().read(path)


def plane_grid(point, normal, n=161):
    """A square grid of the plane through ``point`` with unit ``normal`` covering the plane's disc in the
    ball: (X (n, n, 3), S, T (in-plane coordinates), e1, e2 (in-plane unit axes))."""
    c = np.asarray(point, dtype=float)
    nrm = np.asarray(normal, dtype=float)
    if not (nrm.shape == (3,) and np.all(np.isfinite(nrm)) and np.linalg.norm(nrm) > 0):
        raise ValidationError(f"normal must be a non-zero 3-vector, got {normal!r}")
    nrm = nrm / np.linalg.norm(nrm)
    d = float(np.dot(c, nrm))
    if abs(d) >= 1.0:
        raise ValidationError(f"the plane misses the ball (distance {abs(d):.3g} from the centre)")
    helper = np.eye(3)[int(np.argmin(np.abs(nrm)))]
    e1 = np.cross(nrm, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(nrm, e1)
    rad = np.sqrt(1.0 - d * d)
    s = np.linspace(-rad, rad, n)
    S, T = np.meshgrid(s, s, indexing="xy")
    X = d * nrm + S[..., None] * e1 + T[..., None] * e2
    return X, S, T, e1, e2


def _axis_name(e):
    names = {(1, 0, 0): "x", (0, 1, 0): "y", (0, 0, 1): "z", (-1, 0, 0): "−x", (0, -1, 0): "−y", (0, 0, -1): "−z"}
    return names.get(tuple(np.round(e).astype(int)) if np.allclose(e, np.round(e)) else None,
                     "(" + ", ".join(f"{v:.2f}" for v in e) + ")")


def slice_png(sol, path, fields=("p", "J", "principal_stretch", "principal_compressive_stress"), point=(0, 0, 0),
              normal=(1, 0, 0), n=161, title=None) -> str:
    """Fields of a 3-D answer on a plane (through ``point``, unit ``normal``) as a PNG: one panel per
    field, lesion outlines in white, the healthy-tissue maxima of the principal stretch (▲) and the
    principal compressive stress (▼) marked where they lie within 0.05 of the plane. Returns the path."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    X, S, T, e1, e2 = plane_grid(point, normal, n)
    inside = np.linalg.norm(X, axis=-1) < 1.0 - 1e-9
    if sol.scene.mesh is not None:                # a user mesh: the plane points its elements hold
        from .meshing3d import _outside, locate
        _, ref = locate(sol.mesh, X[inside], curved=sol.curved)
        keep = np.zeros(inside.shape, dtype=bool)
        keep[inside] = _outside(ref.T) <= 1e-8
        inside = keep
    F = sol.fields(X[inside])
    bad = [k for k in fields if k not in F]
    if bad:
        raise ValidationError(f"field must be one of {', '.join(sorted(F))}, got {bad[0]!r}")
    loc = sol.periphery_locations()
    nrm = np.asarray(normal, dtype=float) / np.linalg.norm(normal)
    d = float(np.dot(np.asarray(point, float), nrm))
    fig, axes = plt.subplots(1, len(fields), figsize=(4.3 * len(fields), 4.1), squeeze=False)
    th = np.linspace(0, 2 * np.pi, 300)
    rr = np.sqrt(max(0.0, 1.0 - d * d))
    for ax, k in zip(axes[0], fields):
        V = np.full(S.shape, np.nan)
        V[inside] = F[k]
        im = ax.pcolormesh(S, T, V, shading="auto", cmap="viridis")
        fig.colorbar(im, ax=ax, shrink=0.8)
        for L in sol.scene.lesions:
            ax.contour(S, T, L.level(X), levels=[1.0], colors="w", linewidths=1.0)
        ax.plot(rr * np.cos(th), rr * np.sin(th), "k-", lw=0.8)
        for key, mk in (("max_stretch", "^"), ("max_compressive_stress", "v")):
            P = loc.get(key)
            if P is not None and abs(float(np.dot(P, nrm)) - d) < 0.05:
                ax.plot(np.dot(P, e1), np.dot(P, e2), mk, color="r", ms=8, mec="k")
        ax.set_title(k)
        ax.set_aspect("equal")
        ax.set_xlabel(_axis_name(e1))
        ax.set_ylabel(_axis_name(e2))
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    with atomic_file(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return os.path.abspath(path)
