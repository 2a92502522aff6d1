"""Tetrahedral meshes of the ball with lesions, and of a user's own gmsh mesh.

The coarse mesh of a :class:`~edema_verify.lesions.LesionScene` comes from gmsh (an
optional dependency: ``pip install edema-verify[mesh]``, imported only inside the
functions that call it): the unit ball (``occ.addSphere``) is fragmented with every lesion (a sphere,
or a unit sphere dilated affinely to the ellipsoid's semi-axes), so every lesion surface is
a union of element faces (conforming interfaces); each volume gets a physical group
("tissue", the lesion's name) and the outer sphere the physical group "outer". Element
size h = 1/n, at most ``LESION_SIZE`` × the smallest semi-axis inside and next to a lesion,
growing from there at slope ½ (the lesion's steep pressure needs it inside); gmsh's and
Netgen's optimisers remove the slivers that curving would invert.

Refinement is done here (as in :mod:`edema_verify.meshing`), for the same reasons:
nested levels for Richardson; new nodes on the outer sphere and on the lesion
surfaces *on* them; known parents. Every tetrahedron is split in eight in its own
reference coordinates (four corner children and the inner octahedron cut along its
shortest diagonal); a child vertex is a parent geometry node, and every child edge
gets its geometry midpoint from the parent's quadratic map, then, on a surface, the
point of the analytic surface (sphere or axis-aligned ellipsoid) along the scaled
radius, so a P2 field keeps its third order in L² (quadratic, isoparametric geometry).

A user mesh (:func:`load_msh`) is read with meshio: tetrahedra tagged by physical
volumes, whose names must all have an Lp̄ in the scene's ``regions``, and the physical
surface ``outer`` (u = u_outer and the Robin outflow). It is straight (no analytic
surfaces), keeps its own element orientation, and is refined without snapping.

:meth:`TetMesh.check` runs before every solve and raises :class:`MeshValidationError`
(a :class:`~edema_verify.errors.ValidationError`) naming what is wrong: an inverted or
degenerate element (its index and its volume, quality or Jacobian ratio), an untagged
element or a region without Lp̄ (the region's name), a boundary face that is not tagged
as the outer boundary (an open boundary or a hole), an outer surface that is not closed,
or a surface node off its surface.

Regions: 0 the tissue, i + 1 lesion i (ball meshes); user meshes number their regions
in the order of the scene's ``regions``. Facet tags: −1 interior, 0 the outer boundary,
i + 1 the surface of lesion i (ball meshes; in a user mesh an interface between two
regions is tagged −1: it needs no geometry), −2 an untagged boundary face.
"""
from __future__ import annotations

import functools
import math
import threading
from dataclasses import dataclass, field

import numpy as np

from .errors import Unsupported, ValidationError

__all__ = ["MESH_HINT", "MeshValidationError", "Ellipsoid", "TetMesh", "coarse_ball_mesh", "ball_mesh", "mesh_for",
           "load_msh", "write_ball_msh", "p2_tet_shape", "p1_tet_shape", "REF_NODES", "REF_VERTS", "EDGES", "locate",
           "LESION_SIZE"]

MESH_HINT = "gmsh and meshio are needed for 3-D meshes: pip install edema-verify[mesh]"
LESION_SIZE = 0.6            # element size next to a lesion, relative to its smallest semi-axis
OUTER = 0
_lock = threading.Lock()     # gmsh is one global state

#: the local edges of a tetrahedron in scikit-fem's order (t2e rows) and the reference vertices
EDGES = np.array([(0, 1), (1, 2), (0, 2), (0, 3), (1, 3), (2, 3)])
REF_VERTS = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
#: the ten geometry nodes of a quadratic tetrahedron: vertices, then edge midpoints (EDGES order)
REF_NODES = np.vstack([REF_VERTS, 0.5 * (REF_VERTS[EDGES[:, 0]] + REF_VERTS[EDGES[:, 1]])])


class MeshValidationError(ValidationError):
    """A mesh failed its checks; the message names the element, face or region."""


def _import(name):
    try:
        return __import__(name)
    except ImportError:
        raise Unsupported(MESH_HINT) from None


# ---- shape functions ----------------------------------------------------------------
def _bary(xi):
    xi = np.asarray(xi, dtype=float)
    return np.stack([1.0 - xi[0] - xi[1] - xi[2], xi[0], xi[1], xi[2]])


_DL = np.array([[-1.0, -1.0, -1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])   # ∂λ_k/∂ξ_d


def p1_tet_shape(xi):
    """P1 shape functions (4, ...) at reference points ξ (3, ...) and their derivatives (4, 3, ...)."""
    L = _bary(xi)
    dN = np.broadcast_to(_DL.reshape((4, 3) + (1,) * (L.ndim - 1)), (4, 3) + L.shape[1:]).copy()
    return L, dN


def p2_tet_shape(xi):
    """P2 shape functions (10, ...) in scikit-fem's order (vertices, then the edges of :data:`EDGES`)
    at reference points ξ (3, ...), and their reference derivatives (10, 3, ...)."""
    L = _bary(xi)
    dL = _DL.reshape((4, 3) + (1,) * (L.ndim - 1))
    N = np.empty((10,) + L.shape[1:])
    dN = np.empty((10, 3) + L.shape[1:])
    for k in range(4):
        N[k] = L[k] * (2.0 * L[k] - 1.0)
        dN[k] = (4.0 * L[k] - 1.0) * dL[k]
    for m, (a, b) in enumerate(EDGES):
        N[4 + m] = 4.0 * L[a] * L[b]
        dN[4 + m] = 4.0 * (L[a] * dL[b] + L[b] * dL[a])
    return N, dN


# ---- analytic surfaces --------------------------------------------------------------
@dataclass(frozen=True)
class Ellipsoid:
    """The surface Σ ((x − c)_i / a_i)² = 1 (the outer sphere: c = 0, a = 1)."""
    centre: tuple
    axes: tuple

    def snap(self, P):
        """Points P (k, 3) moved onto the surface along the scaled radius from the centre."""
        c, a = np.asarray(self.centre), np.asarray(self.axes)
        w = (np.asarray(P, dtype=float) - c) / a
        n = np.linalg.norm(w, axis=-1, keepdims=True)
        return c + a * w / np.where(n == 0, 1.0, n)

    def distance(self, P):
        """|level^{1/2} − 1| × min(a): a distance-like measure of points P (k, 3) from the surface."""
        c, a = np.asarray(self.centre), np.asarray(self.axes)
        w = (np.asarray(P, dtype=float) - c) / a
        return np.abs(np.linalg.norm(w, axis=-1) - 1.0) * float(np.min(a))


def _signed_volumes(V):
    """Signed volumes of straight tetrahedra V (3, 4, k)."""
    a, b, c = V[:, 1] - V[:, 0], V[:, 2] - V[:, 0], V[:, 3] - V[:, 0]
    return np.einsum("dk,dk->k", a, np.cross(b, c, axis=0)) / 6.0


def _facet_keys(F, nv):
    F = np.asarray(F, dtype=np.int64)
    return (F[0] * (nv + 1) + F[1]) * (nv + 1) + F[2]


def _skfem_topology(p, t):
    from skfem import MeshTet1
    return MeshTet1(np.ascontiguousarray(p), np.ascontiguousarray(t), sort_t=False)


# ---- the mesh ---------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class TetMesh:
    """Vertices ``p`` (3, nv), tetrahedra ``t`` (4, nel), geometry midpoints ``mid`` (3, ne) in
    scikit-fem's edge order, ``region`` (nel,), the ``region_names``, the analytic ``surfaces``
    (facet tag → :class:`Ellipsoid`; empty for a straight user mesh), the boundary faces tagged
    "outer" (``outer_facets``: vertex triples (3, k); None = every boundary face), ``curved`` (the
    midpoints are the quadratic geometry) and the resolution (n, level)."""
    p: np.ndarray
    t: np.ndarray
    mid: np.ndarray
    region: np.ndarray
    region_names: tuple
    surfaces: dict
    curved: bool = True
    n: int = 0
    level: int = 0
    outer_facets: object = None
    source: str = "gmsh ball"
    _cache: dict = field(default_factory=dict, repr=False)

    # ---- topology (scikit-fem's) ------------------------------------------------
    @functools.cached_property
    def topo(self):
        """scikit-fem's straight MeshTet1 on (p, t) (edges, facets, t2e, f2t, f2e; t kept as given)."""
        return _skfem_topology(self.p, self.t)

    @property
    def nel(self) -> int:
        return self.t.shape[1]

    @property
    def nv(self) -> int:
        return self.p.shape[1]

    @property
    def ne(self) -> int:
        return self.topo.edges.shape[1]

    def nodes(self):
        """The ten geometry nodes of every element, (3, 10, nel) (straight midpoints if not curved)."""
        if "nodes" not in self._cache:
            X = np.concatenate([self.p[:, self.t], self.mid[:, self.topo.t2e]], axis=1)
            if not self.curved:
                X[:, 4:] = 0.5 * (X[:, EDGES[:, 0]] + X[:, EDGES[:, 1]])
            self._cache["nodes"] = X
        return self._cache["nodes"]

    def straight_nodes(self):
        """The ten nodes of the straight elements, (3, 10, nel)."""
        X = self.nodes().copy()
        X[:, 4:] = 0.5 * (X[:, EDGES[:, 0]] + X[:, EDGES[:, 1]])
        return X

    @functools.cached_property
    def facet_tag(self) -> np.ndarray:
        """Tag per facet of :attr:`topo` (module docstring)."""
        f2t, facets = self.topo.f2t, self.topo.facets
        tag = np.full(facets.shape[1], -1, dtype=np.int64)
        bnd = f2t[1] < 0
        if self.outer_facets is None:
            tag[bnd] = OUTER
        else:
            key = _facet_keys(np.sort(facets, axis=0), self.nv)
            outer = np.isin(key, _facet_keys(np.sort(np.asarray(self.outer_facets), axis=0), self.nv))
            tag[bnd & outer] = OUTER
            tag[bnd & ~outer] = -2
        if self.surfaces:
            inner = ~bnd
            ra, rb = self.region[f2t[0]], np.where(inner, self.region[np.maximum(f2t[1], 0)], -1)
            iface = inner & (ra != rb)
            tag[iface] = np.maximum(ra, rb)[iface]
        return tag

    def facets_tagged(self, tag: int) -> np.ndarray:
        return np.flatnonzero(self.facet_tag == tag)

    def boundary_faces(self):
        """(element, local face) of every outer-boundary facet; local face k is opposite vertex k."""
        if "bfaces" not in self._cache:
            f = self.facets_tagged(OUTER)
            e = self.topo.f2t[0, f]
            fv = self.topo.facets[:, f]
            tv = self.t[:, e]
            opp = np.argmax(~np.any(tv[:, None, :] == fv[None, :, :], axis=1), axis=0)
            self._cache["bfaces"] = (e, opp)
        return self._cache["bfaces"]

    # ---- refinement -----------------------------------------------------------
    def refined(self) -> "TetMesh":
        """Every tetrahedron split in eight in its reference coordinates (module docstring)."""
        nv, topo0 = self.nv, self.topo
        loc = np.vstack([self.t, nv + topo0.t2e])               # (10, nel): the parent's geometry nodes
        mids = self.mid if self.curved else 0.5 * (self.p[:, topo0.edges[0]] + self.p[:, topo0.edges[1]])
        new_p = np.ascontiguousarray(np.hstack([self.p, mids]))
        X10 = self.nodes()
        # the inner octahedron's diagonals (opposite edge midpoints) and the ring of four around each
        diag = np.array([(6, 8), (5, 7), (4, 9)])
        ring = {0: (4, 5, 9, 7), 1: (4, 6, 9, 8), 2: (5, 6, 7, 8)}
        lengths = np.stack([np.sum((X10[:, a] - X10[:, b]) ** 2, axis=0) for a, b in diag])
        choice = np.argmin(lengths, axis=0)
        corners = [(0, 4, 6, 7), (1, 4, 5, 8), (2, 5, 6, 9), (3, 7, 8, 9)]
        kids_loc, parent = [], []
        for c in corners:
            kids_loc.append(np.tile(np.array(c)[:, None], (1, self.nel)))
            parent.append(np.arange(self.nel))
        for k, (a, b) in enumerate(diag):
            sel = np.flatnonzero(choice == k)
            r = ring[k]
            for j in range(4):
                kids_loc.append(np.tile(np.array([a, b, r[j], r[(j + 1) % 4]])[:, None], (1, sel.size)))
                parent.append(sel)
        kids_loc, parent = np.hstack(kids_loc), np.concatenate(parent)
        new_t = np.ascontiguousarray(loc[kids_loc, parent])   # (4, 8 nel)
        ref = REF_NODES[kids_loc]                              # (4, nk, 3): child vertices in the parent
        flip = _signed_volumes(new_p[:, new_t]) < 0             # orient every child positively
        new_t[:, flip] = new_t[[1, 0, 2, 3]][:, flip]
        ref[:, flip] = ref[[1, 0, 2, 3]][:, flip]
        topo = _skfem_topology(new_p, new_t)
        if self.curved:
            mid = np.empty((3, topo.edges.shape[1]))
            Xp = X10[:, :, parent]                             # (3, 10, nk)
            for m, (a, b) in enumerate(EDGES):
                N, _ = p2_tet_shape(0.5 * (ref[a] + ref[b]).T)
                mid[:, topo.t2e[m]] = np.einsum("dne,ne->de", Xp, N)
        else:
            mid = 0.5 * (new_p[:, topo.edges[0]] + new_p[:, topo.edges[1]])
        out = TetMesh(p=new_p, t=new_t, mid=mid, region=self.region[parent], region_names=self.region_names,
                      surfaces=self.surfaces, curved=self.curved, n=self.n, level=self.level + 1,
                      outer_facets=None if self.outer_facets is None else _refine_facets(self, topo),
                      source=self.source)
        out.__dict__["topo"] = topo
        out._snap_midpoints()
        return out

    def _snap_midpoints(self):
        """Edge midpoints of every tagged surface onto its analytic surface (in place)."""
        if not (self.curved and self.surfaces):
            return
        tag = self.facet_tag
        for s, surf in self.surfaces.items():
            f = np.flatnonzero(tag == s)
            if f.size:
                edges = np.unique(self.topo.f2e[:, f])
                self.mid[:, edges] = surf.snap(self.mid[:, edges].T).T
        self._cache.pop("nodes", None)

    # ---- scikit-fem ---------------------------------------------------------------
    def skfem(self):
        """scikit-fem mesh: ``MeshTet2`` with the quadratic geometry (curved) or ``MeshTet1``;
        boundary "outer"; subdomains named by ``region_names``."""
        if "skfem" not in self._cache:
            from skfem import MeshTet1, MeshTet2
            m = (MeshTet2(np.ascontiguousarray(np.hstack([self.p, self.mid])), self.t, sort_t=False) if self.curved
                 else MeshTet1(self.p, self.t, sort_t=False))
            m = m.with_boundaries({"outer": self.facets_tagged(OUTER)})
            m = m.with_subdomains({nm: np.flatnonzero(self.region == i) for i, nm in enumerate(self.region_names)})
            self._cache["skfem"] = m
        return self._cache["skfem"]

    # ---- checks ---------------------------------------------------------------
    def jacobians(self, pts=None):
        """det of the element maps at reference points ``pts`` (3, k) (default: the ten nodes and
        the centroid), shape (nel, k)."""
        if pts is None:
            pts = np.vstack([REF_NODES, [[0.25, 0.25, 0.25]]]).T
        _, dN = p2_tet_shape(pts)                              # (10, 3, k)
        D = np.einsum("dne,nak->ekda", self.nodes(), dN)       # (nel, k, 3, 3)
        return np.linalg.det(D)

    def check(self, min_ratio: float = 0.01, min_quality: float = 1e-3, known_regions=None) -> dict:
        """Raise :class:`MeshValidationError` naming the first problem (module docstring); returns
        statistics. ``known_regions``: the names that have an Lp̄ (default: every region name)."""
        names = self.region_names
        if known_regions is not None:
            missing = [nm for i, nm in enumerate(names) if np.any(self.region == i) and nm not in known_regions]
            if missing:
                raise MeshValidationError(f"region {missing[0]!r} of the mesh has no Lp (give it in the scene's "
                                          f"regions; they name {sorted(known_regions)})")
        bad = np.flatnonzero((self.region < 0) | (self.region >= len(names)))
        if bad.size:
            raise MeshValidationError(f"element {int(bad[0])} is not tagged with any region "
                                      f"({bad.size} untagged elements): every tetrahedron must belong to a "
                                      f"physical volume")
        V = self.p[:, self.t]
        vol = _signed_volumes(V)
        edge = np.max([np.linalg.norm(V[:, a] - V[:, b], axis=0) for a, b in EDGES], axis=0)
        quality = 6.0 * math.sqrt(2.0) * vol / np.maximum(edge, 1e-300) ** 3       # 1 for a regular tetrahedron
        e = int(np.argmin(quality))
        if not quality[e] > 0:
            raise MeshValidationError(f"element {e} is inverted or degenerate (signed volume {vol[e]:.3g})")
        if quality[e] < min_quality:
            raise MeshValidationError(f"element {e} is degenerate: quality 6√2·V/ℓ³ = {quality[e]:.3g} < "
                                      f"{min_quality:g}")
        if self.curved:
            J = self.jacobians()
            ratio = np.min(J, axis=1) / np.max(J, axis=1)
            e = int(np.argmin(ratio))
            if ratio[e] < min_ratio:
                raise MeshValidationError(f"element {e} is inverted or degenerate in its curved geometry "
                                          f"(Jacobian ratio {ratio[e]:.3g} < {min_ratio})")
        tag = self.facet_tag
        open_ = np.flatnonzero(tag == -2)
        if open_.size:
            f = int(open_[0])
            raise MeshValidationError(f"open boundary: boundary face {f} (vertices "
                                      f"{self.topo.facets[:, f].tolist()}, element {int(self.topo.f2t[0, f])}) "
                                      f"is not tagged 'outer' ({open_.size} such faces)")
        outer = self.facets_tagged(OUTER)
        if outer.size == 0:
            raise MeshValidationError("the mesh has no outer boundary faces")
        counts = np.bincount(self.topo.f2e[:, outer].ravel(), minlength=self.ne)
        if np.any((counts != 0) & (counts != 2)):
            k = int(np.flatnonzero((counts != 0) & (counts != 2))[0])
            raise MeshValidationError(f"the outer boundary is not a closed surface: edge {k} (vertices "
                                      f"{self.topo.edges[:, k].tolist()}) borders {int(counts[k])} outer faces")
        off = 0.0
        for s, surf in self.surfaces.items():
            f = np.flatnonzero(tag == s)
            if f.size == 0:
                continue
            P = self.p[:, np.unique(self.topo.facets[:, f])].T
            if self.curved:
                P = np.vstack([P, self.mid[:, np.unique(self.topo.f2e[:, f])].T])
            off = max(off, float(np.max(surf.distance(P))))
        if off > 1e-10:
            raise MeshValidationError(f"surface nodes off their surface by {off:.2e}")
        return {"elements": int(self.nel), "vertices": int(self.nv), "min_quality": float(np.min(quality)),
                "surface_offset": off, "regions": {nm: int(np.sum(self.region == i)) for i, nm in enumerate(names)}}

    def volumes(self, order: int = 4):
        """Volume of every region (quadrature of the element maps)."""
        from skfem.quadrature import get_quadrature
        from skfem.refdom import RefTet
        X, W = get_quadrature(RefTet, order)
        J = np.abs(self.jacobians(X))
        return np.bincount(self.region, J @ W, minlength=len(self.region_names))


def _refine_facets(parent: TetMesh, topo):
    """The children (vertex triples) of the parent's tagged outer faces: the new mesh's boundary
    faces whose vertices (parent vertices or parent edge midpoints) span one tagged parent face."""
    bnd = np.flatnonzero(topo.f2t[1] < 0)
    F = topo.facets[:, bnd]
    nv, edges = parent.nv, parent.topo.edges
    owners = np.where(F.T[..., None] < nv, np.stack([F.T, F.T], -1), edges.T[np.maximum(F.T - nv, 0)])   # (k, 3, 2)
    own = np.sort(owners.reshape(-1, 6), axis=1)
    # the distinct parent vertices of each child face: exactly three, forming a tagged parent face
    first = np.ones_like(own, dtype=bool)
    first[:, 1:] = own[:, 1:] != own[:, :-1]
    count = first.sum(axis=1)
    keys = set(_facet_keys(np.sort(np.asarray(parent.outer_facets), axis=0), nv).tolist())
    keep = np.zeros(F.shape[1], dtype=bool)
    for i in np.flatnonzero(count == 3):
        keep[i] = int(_facet_keys(own[i][first[i]][:, None], nv)[0]) in keys
    return F[:, keep]


# ---- the coarse mesh (gmsh) --------------------------------------------------------
def _lesion_entity(occ, L):
    c, a = L.centre, L.semi_axes
    if L.is_sphere:
        return occ.addSphere(c[0], c[1], c[2], a[0])
    s = occ.addSphere(c[0], c[1], c[2], 1.0)
    occ.dilate([(3, s)], c[0], c[1], c[2], a[0], a[1], a[2])
    return s


def _build_ball(gmsh, lesions, n, names):
    """Ball plus lesions in the current gmsh model, meshed; physical groups per region and "outer"."""
    occ = gmsh.model.occ
    ball = occ.addSphere(0, 0, 0, 1.0)
    tools = [_lesion_entity(occ, L) for L in lesions]
    vol_of = {}
    if tools:
        _, omap = occ.fragment([(3, ball)], [(3, s) for s in tools])
        lesion_vols = [[t for d, t in omap[1 + i] if d == 3] for i in range(len(lesions))]
        taken = {t for v in lesion_vols for t in v}
        vol_of[0] = [t for d, t in omap[0] if d == 3 and t not in taken]
        for i, v in enumerate(lesion_vols):
            vol_of[i + 1] = v
    else:
        vol_of[0] = [ball]
    occ.synchronize()
    for r, vols in vol_of.items():
        gmsh.model.addPhysicalGroup(3, vols, name=names[r])
    outer = gmsh.model.getBoundary([(3, t) for t in vol_of[0]], combined=False, oriented=False)
    lesion_surfs = {abs(t) for r in range(1, len(lesions) + 1)
                    for _, t in gmsh.model.getBoundary([(3, v) for v in vol_of[r]], combined=False, oriented=False)}
    gmsh.model.addPhysicalGroup(2, sorted({abs(t) for _, t in outer} - lesion_surfs), name="outer")
    h = 1.0 / n
    size_les = [(np.array(L.centre), np.array(L.semi_axes), min(h, LESION_SIZE * min(L.semi_axes))) for L in lesions]

    def size(dim, tag, x, y, z, lc):
        s = h
        X = np.array([x, y, z])
        for c, a, hl in size_les:
            rel = float(np.linalg.norm((X - c) / a))
            s = min(s, hl if rel < 1.0 else hl + 0.5 * (rel - 1.0) * float(np.min(a)))
        return s

    for opt, v in (("Mesh.MeshSizeExtendFromBoundary", 0), ("Mesh.MeshSizeFromPoints", 0),
                   ("Mesh.MeshSizeFromCurvature", 0), ("Mesh.MeshSizeMax", h), ("Mesh.Algorithm", 6),
                   ("Mesh.Algorithm3D", 1), ("Mesh.Optimize", 1), ("Mesh.OptimizeNetgen", 1)):
        gmsh.option.setNumber(opt, v)
    gmsh.model.mesh.setSizeCallback(size)
    gmsh.model.mesh.generate(3)
    return vol_of


def _gmsh_session(fn):
    gmsh = _import("gmsh")
    with _lock:
        started = not gmsh.isInitialized()
        if started:
            gmsh.initialize(readConfigFiles=False)
        try:
            gmsh.option.setNumber("General.Terminal", 0)
            gmsh.option.setNumber("General.NumThreads", 1)
            gmsh.model.add(f"edema-ball-{threading.get_ident()}")
            try:
                return fn(gmsh)
            finally:
                gmsh.model.remove()
        finally:
            if started:
                gmsh.finalize()


def _region_names(lesions):
    names = ["tissue"]
    for i, L in enumerate(lesions):
        nm = L.name or f"lesion{i}"
        names.append(nm if nm not in names else f"{nm}{i}")
    return tuple(names)


def _surfaces(lesions):
    s = {OUTER: Ellipsoid((0.0, 0.0, 0.0), (1.0, 1.0, 1.0))}
    for i, L in enumerate(lesions):
        s[i + 1] = Ellipsoid(tuple(L.centre), tuple(L.semi_axes))
    return s


def coarse_ball_mesh(lesions, n: int) -> TetMesh:
    """The coarse tetrahedral mesh (gmsh) of the unit ball with ``lesions`` (Lesion objects), size 1/n."""
    names = _region_names(lesions)

    def run(gmsh):
        vol_of = _build_ball(gmsh, lesions, n, names)
        tags, xyz, _ = gmsh.model.mesh.getNodes()
        index = np.full(int(tags.max()) + 1, -1, dtype=np.int64)
        index[tags] = np.arange(tags.size)
        tets, region = [], []
        for r, vols in vol_of.items():
            for v in vols:
                types, _, nodes = gmsh.model.mesh.getElements(3, v)
                for ty, nd in zip(types, nodes):
                    if ty == 4:                                  # 4-node tetrahedron
                        tets.append(index[np.asarray(nd, dtype=np.int64)].reshape(-1, 4).T)
                        region.append(np.full(tets[-1].shape[1], r))
        return xyz.reshape(-1, 3), np.hstack(tets), np.concatenate(region)

    xyz, t, region = _gmsh_session(run)
    return _from_arrays(xyz, t, region, names, _surfaces(lesions), n)


def _from_arrays(xyz, t, region, names, surfaces, n, curved=True, outer_facets=None, source="gmsh ball",
                 orient=True):
    """A TetMesh from vertex coordinates (k, 3) and tetrahedra (4, nel): unused vertices dropped,
    orientation made positive (``orient``; a user mesh keeps its own, so that an inverted element is
    reported by the check), surface vertices and midpoints put on their analytic surfaces."""
    used = np.unique(t)
    renum = np.full(xyz.shape[0], -1, dtype=np.int64)
    renum[used] = np.arange(used.size)
    p, t = np.ascontiguousarray(xyz[used].T), np.ascontiguousarray(renum[t])
    if outer_facets is not None:
        outer_facets = renum[np.asarray(outer_facets)]
    if orient:
        flip = _signed_volumes(p[:, t]) < 0
        t[[0, 1]] = np.where(flip, t[[1, 0]], t[[0, 1]])
    topo = _skfem_topology(p, t)
    mid = 0.5 * (p[:, topo.edges[0]] + p[:, topo.edges[1]])
    m = TetMesh(p=p, t=t, mid=mid, region=np.asarray(region, dtype=np.int64), region_names=tuple(names),
                surfaces=surfaces, curved=curved and bool(surfaces), n=n, level=0, outer_facets=outer_facets,
                source=source)
    m.__dict__["topo"] = topo
    if surfaces:
        tag = m.facet_tag
        for s, surf in surfaces.items():
            vs = np.unique(topo.facets[:, np.flatnonzero(tag == s)])
            p[:, vs] = surf.snap(p[:, vs].T).T
        m.mid[:] = 0.5 * (p[:, topo.edges[0]] + p[:, topo.edges[1]])
        m._snap_midpoints()
    return m


@functools.lru_cache(maxsize=16)
def _ball_mesh_cached(lesions: tuple, n: int, level: int) -> TetMesh:
    if level == 0:
        return coarse_ball_mesh(lesions, n)
    return _ball_mesh_cached(lesions, n, level - 1).refined()


def ball_mesh(lesions, n: int, level: int = 0, check: bool = True) -> TetMesh:
    """The checked mesh (n, level) of the ball with ``lesions``, cached (levels are built from the
    cached previous level, so they are nested)."""
    m = _ball_mesh_cached(tuple(lesions), int(n), int(level))
    if check and "checked" not in m._cache:
        m._cache["checked"] = m.check()
    return m


@functools.lru_cache(maxsize=8)
def _user_mesh_cached(path, names, level):
    if level == 0:
        return load_msh(path, names)
    return _user_mesh_cached(path, names, level - 1).refined()


def mesh_for(scene, n: int, level: int = 0) -> TetMesh:
    """The checked mesh of a lesion scene: the ball with its lesions (size 1/n), or its user mesh
    (``scene.mesh``; n is ignored) with every region given an Lp̄ in ``scene.regions``, refined
    ``level`` times."""
    if scene.mesh is None:
        return ball_mesh(scene.lesions, n, level)
    m = _user_mesh_cached(scene.mesh, tuple(nm for nm, _ in scene.regions), int(level))
    if "checked" not in m._cache:
        m._cache["checked"] = m.check(known_regions={nm for nm, _ in scene.regions})
    return m


# ---- user meshes ---------------------------------------------------------------------
def load_msh(path, region_order=()) -> TetMesh:
    """A user's own mesh (gmsh ``.msh``, or any format meshio reads with named physical groups):
    its tetrahedra by physical volume (``region_order`` puts those names first, in that order,
    e.g. the scene's ``regions``) and the physical surface named ``outer``. Raises
    :class:`MeshValidationError` for a missing or unreadable file, a mesh without tetrahedra or
    without an "outer" group; elements in no physical volume get region −1, which
    :meth:`TetMesh.check` reports (as :func:`mesh_for` runs it)."""
    meshio = _import("meshio")
    import os
    if not os.path.isfile(path):
        raise MeshValidationError(f"mesh file {path!r} does not exist")
    try:
        Mo = meshio.read(path)
    except Exception as exc:                      # meshio raises many kinds for a bad file
        raise MeshValidationError(f"mesh file {path!r} cannot be read: {exc}") from None
    groups = {name: (int(v[0]), int(v[1])) for name, v in (Mo.field_data or {}).items()}
    phys = Mo.cell_data.get("gmsh:physical")
    tets, tet_tags, tris, tri_tags = [], [], [], []
    for i, blk in enumerate(Mo.cells):
        tag = np.asarray(phys[i]) if phys is not None else np.full(len(blk.data), -1)
        if blk.type in ("tetra", "tetra10"):
            tets.append(np.asarray(blk.data)[:, :4])
            tet_tags.append(tag)
        elif blk.type in ("triangle", "triangle6"):
            tris.append(np.asarray(blk.data)[:, :3])
            tri_tags.append(tag)
    if not tets:
        raise MeshValidationError(f"mesh file {path!r} has no tetrahedra")
    T, Tt = np.vstack(tets).T, np.concatenate(tet_tags)
    vol_names = {tag: nm for nm, (tag, dim) in groups.items() if dim == 3}
    names = list(region_order) + sorted(set(vol_names.values()) - set(region_order))
    region = np.array([names.index(vol_names[g]) if g in vol_names else -1 for g in Tt], dtype=np.int64)
    if "outer" not in groups or groups["outer"][1] != 2:
        raise MeshValidationError(f"mesh file {path!r} has no physical surface named 'outer' (the outer "
                                  f"boundary: u = 0 and the Robin outflow); its groups: {sorted(groups)}")
    otag = groups["outer"][0]
    F = np.vstack(tris).T[:, np.concatenate(tri_tags) == otag] if tris else np.zeros((3, 0), dtype=np.int64)
    return _from_arrays(np.asarray(Mo.points, dtype=float)[:, :3], T, region, tuple(names), {}, 0, curved=False,
                        outer_facets=F, source=f"user mesh {path}", orient=False)


def write_ball_msh(path, lesions=(), n: int = 3, drop_outer_faces: int = 0) -> str:
    """Write the gmsh mesh of the ball with ``lesions`` to ``path`` (format 4.1, physical groups per
    region and "outer"): the user-mesh form of a ball scene. ``drop_outer_faces`` removes that many
    triangles from the "outer" group (a damaged mesh, for tests)."""
    names = _region_names(lesions)

    def run(gmsh):
        _build_ball(gmsh, lesions, n, names)
        if drop_outer_faces:
            for dim, tag in gmsh.model.getPhysicalGroups(2):
                ent = int(gmsh.model.getEntitiesForPhysicalGroup(dim, tag)[0])
                etypes, etags, enodes = gmsh.model.mesh.getElements(2, ent)
                gmsh.model.mesh.removeElements(2, ent)
                gmsh.model.mesh.addElements(2, ent, [etypes[0]], [etags[0][drop_outer_faces:]],
                                            [enodes[0][3 * drop_outer_faces:]])
        gmsh.option.setNumber("Mesh.SaveAll", 0)
        gmsh.option.setNumber("Mesh.MshFileVersion", 4.1)
        from .vtkout import atomic_file
        with atomic_file(path, suffix=".msh") as tmp:
            gmsh.write(tmp)
        return path

    return _gmsh_session(run)


# ---- point location ---------------------------------------------------------------
def _tet_inverse(V):
    """Inverse of the straight maps ξ ↦ V0 + [V1 − V0, V2 − V0, V3 − V0] ξ, (k, 3, 3)."""
    D = np.stack([V[:, 1] - V[:, 0], V[:, 2] - V[:, 0], V[:, 3] - V[:, 0]], axis=-1)     # (3, k, 3)
    return np.linalg.inv(np.moveaxis(D, 1, 0))


def _outside(r):
    """How far reference points (..., 3) are outside the reference tetrahedron (0 inside)."""
    lam = np.concatenate([1.0 - r.sum(axis=-1, keepdims=True), r], axis=-1)
    return np.maximum(-lam.min(axis=-1), 0.0)


def locate(mesh: TetMesh, X, candidates: int = 12, curved=None):
    """Element and reference coordinates ξ (3, k) of Cartesian points X (k, 3). Each point is tried
    in the ``candidates`` elements with the nearest centroids, first with the straight tetrahedron's
    barycentric coordinates (exact for straight elements); a curved element is then searched by
    Newton on its quadratic map. A point outside the discrete domain (e.g. on the exact sphere, just
    outside the discrete one) goes to the candidate it is least outside of (extrapolation).
    Returns (elem (k,), ref (3, k))."""
    from scipy.spatial import cKDTree
    X = np.asarray(X, dtype=float).reshape(-1, 3)
    curved = mesh.curved if curved is None else curved
    key = ("locate", curved)
    if key not in mesh._cache:
        X10 = mesh.nodes() if curved else mesh.straight_nodes()
        V = X10[:, :4]
        straight = 0.5 * (V[:, EDGES[:, 0]] + V[:, EDGES[:, 1]])
        bent = np.any(np.abs(X10[:, 4:] - straight) > 1e-14, axis=(0, 1))
        mesh._cache[key] = (cKDTree(V.mean(axis=1).T), X10, _tet_inverse(V), bent)
    tree, X10, Tinv, bent = mesh._cache[key]
    k = min(candidates, mesh.nel)
    npt = X.shape[0]
    elem = np.empty(npt, dtype=np.int64)
    ref = np.empty((3, npt))
    step = 100_000
    for a in range(0, npt, step):
        sl = slice(a, min(a + step, npt))
        _, cand = tree.query(X[sl], k=k)
        cand = cand.reshape(-1, k)
        P = X[sl]
        r = np.einsum("pkab,pkb->pka", Tinv[cand], P[:, None, :] - X10[:, 0, cand].transpose(1, 2, 0))
        out = _outside(r)
        todo = bent[cand] & (out < 0.2)                       # curved candidates near the point: Newton
        if np.any(todo):
            pi, ci = np.nonzero(todo)
            e = cand[pi, ci]
            rr = r[pi, ci].T.copy()
            Xe = X10[:, :, e]
            tgt = P[pi].T
            for _ in range(12):
                N, dN = p2_tet_shape(rr)
                x = np.einsum("dne,ne->de", Xe, N)
                D = np.einsum("dne,nae->eda", Xe, dN)
                d = np.linalg.solve(D, (tgt - x).T[..., None])[..., 0].T
                rr += d
                if np.max(np.abs(d)) < 1e-14:
                    break
            r[pi, ci] = rr.T
            out[pi, ci] = _outside(rr.T)
        best = np.argmin(out, axis=1)
        rows = np.arange(cand.shape[0])
        elem[sl] = cand[rows, best]
        ref[:, sl] = r[rows, best].T
    # a point none of its nearest-centroid candidates holds may still be inside (a long element's
    # centroid lies far from its corners): search more candidates for those before extrapolating
    miss = np.flatnonzero(_outside(ref.T) > 1e-10)
    if miss.size and k < mesh.nel:
        e2, r2 = locate(mesh, X[miss], candidates=min(8 * k, mesh.nel), curved=curved)
        better = _outside(r2.T) < _outside(ref[:, miss].T)
        elem[miss[better]], ref[:, miss[better]] = e2[better], r2[:, better]
    return elem, ref
