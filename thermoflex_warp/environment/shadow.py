"""Self-shadowing (``[environment] self_shadowing = true``): the hub box and the plates shade the plates.

One ``wp.Mesh`` in hub axes holds the hub box (``[hub] size``, centred on the hub's centre of
mass, axis-aligned: 12 triangles) and every plate's node grid (2 triangles an element), its
nodes moved by the transverse deflection w that the heating sees (:meth:`SelfShadow.refit`, a
BVH refit, no rebuild).  Per quadrature point and face, a ray toward the sun decides whether the
face is sunlit (kernels/shadow.py); the heating's solar components are multiplied by it.  The
Earth's shadow stays the orbit model's f_sun.  Albedo and Earth IR are multiplied by the share of
each face's Earth view that the hub and panels leave, estimated from ``earth_samples`` rays a
point toward the visible Earth disc (docs/shading.md gives the method, its error and its limits).
"""
import numpy as np
import warp as wp

from ..kernels import shadow as ks

#: ray-origin offset along the sun-facing normal, relative to the scene's extent: float32 carries
#: ~6e-8 of the coordinates' size, the triangle test a few of those; 1e-5 clears them by ~100x
EPS_RELATIVE = 1e-5

#: rays per point toward the visible Earth disc (docs/shading.md gives the error of this count)
EARTH_SAMPLES = 64

#: the hub box's 12 triangles over its vertices (i, j, k) -> index 4 i + 2 j + k, corner (+-x, +-y, +-z)
BOX_TRIANGLES = np.array([
    [0, 1, 3], [0, 3, 2],        # x = -sx/2
    [4, 6, 7], [4, 7, 5],        # x = +sx/2
    [0, 4, 5], [0, 5, 1],        # y = -sy/2
    [2, 3, 7], [2, 7, 6],        # y = +sy/2
    [0, 2, 6], [0, 6, 4],        # z = -sz/2
    [1, 5, 7], [1, 7, 3],        # z = +sz/2
], dtype=np.int32)


def box_vertices(size) -> np.ndarray:
    """(8, 3) corners of the hub box of edges ``size`` [m], centred on the origin, index 4 i + 2 j + k."""
    h = 0.5 * np.asarray(size, dtype=float)
    return np.array([[(2 * i - 1) * h[0], (2 * j - 1) * h[1], (2 * k - 1) * h[2]]
                     for i in (0, 1) for j in (0, 1) for k in (0, 1)])


def plate_triangles(mesh) -> np.ndarray:
    """(2 n_elements, 3) triangles of a plate mesh: (n0, n1, n2) and (n0, n2, n3) of each element
    (the split of kernels/shadow.triangle_w)."""
    c = mesh.connectivity
    return np.concatenate([c[:, [0, 1, 2]], c[:, [0, 2, 3]]]).astype(np.int32)


class SelfShadow:
    """The shadow mesh of a satellite (hub box + plates) on one device, and its ray casts."""

    def __init__(self, meshes, hub_size, device="cpu", earth_samples=EARTH_SAMPLES):
        self.meshes = list(meshes)
        self.device = device
        #: rays per point toward the visible Earth (albedo and IR view correction; 0: none)
        self.earth_samples = int(earth_samples)
        box = box_vertices(hub_size)
        pts, tris, self.offsets = [box], [BOX_TRIANGLES], []
        off = len(box)
        for m in self.meshes:
            self.offsets.append(off)
            pts.append(m.to_hub(m.nodes))
            tris.append(plate_triangles(m) + off)
            off += m.n_nodes
        points = np.vstack(pts)
        #: [m] size of the scene: the largest distance of a vertex from the hub centre, plates flat
        self.extent = float(np.max(np.linalg.norm(points, axis=1)))
        #: [m] ray-origin offset along the sun-facing normal
        self.eps = EPS_RELATIVE * self.extent
        self.points = wp.array(points.astype(np.float32), dtype=wp.vec3f, device=device)
        self.indices = wp.array(np.concatenate(tris).ravel(), dtype=wp.int32, device=device)
        self.mesh = wp.Mesh(points=self.points, indices=self.indices)
        max_t = 8.0 * self.extent + 1.0        # longer than any chord of the scene, bent plates included
        self._max_t = max_t
        self.geometry = [ks.make_geometry(self.mesh.id, m.root, m.C_BP, self.eps, max_t) for m in self.meshes]
        self._xy = [wp.array(m.nodes, dtype=wp.float64, device=device) for m in self.meshes]
        self._zero = [wp.zeros((m.n_nodes, 4), dtype=wp.float64, device=device) for m in self.meshes]
        nq = [m.quadrature[0].shape[0] for m in self.meshes]
        self._lit = [wp.zeros((2, q, m.n_elements), dtype=wp.float64, device=device) for q, m in zip(nq, self.meshes)]
        self._view = [wp.zeros((4, q, m.n_elements), dtype=wp.float64, device=device) for q, m in zip(nq, self.meshes)]
        self._point_bufs = {}
        self.n_triangles = int(self.indices.shape[0] // 3)

    @property
    def n_points(self) -> int:
        """Quadrature points over all plates (each cast at most one ray a call)."""
        return sum(m.n_elements * m.quadrature[0].shape[0] for m in self.meshes)

    def refit(self, slopes=None, axes=None):
        """Move the plate nodes to the deflection w of ``slopes`` (per plate a device (n_nodes, 4)
        slope field, or None: undeformed) and refit the BVH; ``axes``: {plate: C} the current axes of
        plates that a drive turns (hub axes; about an axis through the root, which stays)."""
        slopes = [None] * len(self.meshes) if slopes is None else slopes
        axes = axes or {}
        for i, (m, xy, sl, z, off) in enumerate(zip(self.meshes, self._xy, slopes, self._zero, self.offsets)):
            C = axes.get(i, m.C_BP)
            if i in axes:
                self.geometry[i] = ks.make_geometry(self.mesh.id, m.root, C, self.eps, self._max_t)
            ks.launch_mesh_points(xy, z if sl is None else sl, m.root, C, off, self.points, self.device)
        self.mesh.refit()

    # ------------------------------------------------------------------ ray casts of one plate
    def shade_elements(self, i, heater, params, slopes=None, flux=None, solar=True, earth_samples=None):
        """Ray casts of plate i's quadrature points: (lit, view), device arrays (2, nq, n_elements) and
        (4, nq, n_elements).  lit: (top, bottom) 1 where that face faces the sun and no triangle
        blocks it (with ``solar``); view: the unhidden share of the (albedo top, bottom, IR top,
        bottom) Earth view from ``earth_samples`` rays a point (default :attr:`earth_samples`; 0:
        not computed).  With ``flux`` (the heater's (6, nq, n_elements) output) its solar, albedo
        and IR rows are multiplied by them.  ``params``: the heating's kernel parameters (attitude,
        sun, nadir, deformed flag); the mesh must be refit for the same state."""
        m = self.meshes[i]
        n_earth = self.earth_samples if earth_samples is None else int(earth_samples)
        lit, view = self._lit[i], self._view[i]
        ks.launch_element_shadow(heater.conn, self._xy[i], heater.qp, self._zero[i] if slopes is None else slopes,
                                 m.a, m.b, params, self.geometry[i], solar, n_earth, flux is not None, lit, view,
                                 lit if flux is None else flux, self.device)
        return lit, view

    def shade_points(self, i, heater, params, slopes=None, flux=None, solar=True, earth_samples=None):
        """The same at plate i's chosen points (``heater.set_points``): (n_points, 2) and (n_points, 4);
        ``flux`` the heater's (n_points, 6) point output."""
        m = self.meshes[i]
        n = heater.n_points
        n_earth = self.earth_samples if earth_samples is None else int(earth_samples)
        bufs = self._point_bufs.get((i, n))
        if bufs is None:
            bufs = self._point_bufs[(i, n)] = (wp.zeros((n, 2), dtype=wp.float64, device=self.device),
                                               wp.zeros((n, 4), dtype=wp.float64, device=self.device))
        lit, view = bufs
        ks.launch_point_shadow(heater.conn, self._xy[i], heater._pe, heater._pst,
                               self._zero[i] if slopes is None else slopes, m.a, m.b, params, self.geometry[i],
                               solar, n_earth, flux is not None, lit, view, lit if flux is None else flux,
                               self.device)
        return lit, view

    def element_sunlit(self, i, heater, params, slopes=None) -> np.ndarray:
        """(n_elements, 2) sunlit share of each element's (top, bottom) face [-] (quadrature-weighted)."""
        lit = self.shade_elements(i, heater, params, slopes, earth_samples=0)[0].numpy()      # (2, nq, ne)
        w = self.meshes[i].quadrature[1]
        return np.einsum("fqe,q->ef", lit, w)

    def illuminated_fraction(self, i, heater, params, slopes=None, face="top") -> float:
        """Sunlit share of plate i's ``face`` area [-]: sum over points of weight x element area x
        lit, over the plate's area (every element has the same area a b)."""
        return float(self.element_sunlit(i, heater, params, slopes)[:, 0 if face == "top" else 1].mean())
