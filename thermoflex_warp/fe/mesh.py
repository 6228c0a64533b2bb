"""Structured rectangular plate meshes: numbering, quadrature and geometry.

Plate axes P: origin at the root-edge midpoint, x along the span (0 <= x <= L), y across
(-W/2 <= y <= W/2), z the top-face normal.  ``nx`` elements along the span, ``ny`` across.

Numbering (one convention for every field):
- node ``i + (nx + 1) j`` at ``(i a, -W/2 + j b)``, ``a = L/nx``, ``b = W/ny``;
- element ``ex + nx ey`` with corners counter-clockwise ``(ex, ey), (ex+1, ey), (ex+1, ey+1),
  (ex, ey+1)`` (reference coordinates s, t in [0, 1]);
- thermal dofs interleaved per node: ``2 n`` = T0 [K], ``2 n + 1`` = T1 [K/m];
- structural dofs interleaved per node: ``6 n + (0..5)`` = w [m], w_x [-], w_y [-],
  w_xy [1/m], u [m], v [m];
- the root edge is the node column i = 0 (x = 0).
"""
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

#: direction (plate axes, 0 = x, 1 = y, 2 = z) of each of the six nodal dofs (w, w_x, w_y, w_xy, u, v)
DOF_DIRECTION = np.array([2, 2, 2, 2, 0, 1])

THERMAL_FIELDS = ("T0", "T1")
STRUCTURAL_FIELDS = ("w", "w_x", "w_y", "w_xy", "u", "v")


def gauss_unit(n: int):
    """n-point Gauss-Legendre rule on [0, 1]: (points, weights)."""
    x, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (x + 1.0), 0.5 * w


def gauss_square(n: int):
    """n x n tensor Gauss rule on the unit square: points (n*n, 2) as (s, t), weights (n*n,)."""
    x, w = gauss_unit(n)
    s, t = np.meshgrid(x, x, indexing="xy")
    ws, wt = np.meshgrid(w, w, indexing="xy")
    return np.column_stack([s.ravel(), t.ravel()]), (ws * wt).ravel()


def plate_axes(span_axis, normal_axis) -> np.ndarray:
    """C_BP: columns are the plate x, y, z axes in hub axes (y = z cross x)."""
    x = np.asarray(span_axis, dtype=float)
    z = np.asarray(normal_axis, dtype=float)
    x = x / np.linalg.norm(x)
    z = z - np.dot(z, x) * x
    z = z / np.linalg.norm(z)
    y = np.cross(z, x)
    return np.column_stack([x, y, z])


@dataclass(frozen=True)
class PlateMesh:
    """A structured mesh of one plate.  Lengths in metres."""

    length: float
    width: float
    nx: int
    ny: int
    quad_order: int = 2
    root: np.ndarray = field(default_factory=lambda: np.zeros(3))
    C_BP: np.ndarray = field(default_factory=lambda: np.eye(3))

    @classmethod
    def from_plate(cls, plate, quad_order: int = 2) -> "PlateMesh":
        return cls(float(plate.length), float(plate.width), int(plate.mesh[0]), int(plate.mesh[1]),
                   quad_order, np.asarray(plate.root, dtype=float),
                   plate_axes(plate.span_axis, plate.normal_axis))

    # sizes -----------------------------------------------------------------
    @property
    def a(self) -> float:
        """Element size along the span [m]."""
        return self.length / self.nx

    @property
    def b(self) -> float:
        """Element size across [m]."""
        return self.width / self.ny

    @property
    def n_nodes(self) -> int:
        return (self.nx + 1) * (self.ny + 1)

    @property
    def n_elements(self) -> int:
        return self.nx * self.ny

    @property
    def area(self) -> float:
        return self.length * self.width

    # geometry ----------------------------------------------------------------
    @cached_property
    def nodes(self) -> np.ndarray:
        """(n_nodes, 2) node coordinates (x, y) in plate axes [m]."""
        x = np.linspace(0.0, self.length, self.nx + 1)
        y = np.linspace(-0.5 * self.width, 0.5 * self.width, self.ny + 1)
        X, Y = np.meshgrid(x, y, indexing="xy")
        return np.column_stack([X.ravel(), Y.ravel()])

    @cached_property
    def connectivity(self) -> np.ndarray:
        """(n_elements, 4) corner node indices, counter-clockwise, int32."""
        ex, ey = np.meshgrid(np.arange(self.nx), np.arange(self.ny), indexing="xy")
        ex, ey = ex.ravel(), ey.ravel()
        n0 = ex + (self.nx + 1) * ey
        return np.column_stack([n0, n0 + 1, n0 + self.nx + 2, n0 + self.nx + 1]).astype(np.int32)

    @cached_property
    def element_origin(self) -> np.ndarray:
        """(n_elements, 2) lower-left corner (x0, y0) of each element [m]."""
        return self.nodes[self.connectivity[:, 0]]

    @cached_property
    def quadrature(self):
        """(points (nq, 2) in reference (s, t), weights (nq,) summing to 1)."""
        return gauss_square(self.quad_order)

    def to_hub(self, xy: np.ndarray, z=0.0) -> np.ndarray:
        """Plate-axes points (..., 2) (and normal offset z) -> hub axes (..., 3) [m]."""
        xy = np.asarray(xy, dtype=float)
        p = np.concatenate([xy, np.broadcast_to(z, xy.shape[:-1])[..., None]], axis=-1)
        return self.root + p @ self.C_BP.T

    def locate(self, x: float, y: float):
        """Element and reference coordinates (s, t) of a plate point (x, y) [m]."""
        if not (-1e-12 <= x <= self.length * (1 + 1e-12)) or abs(y) > 0.5 * self.width * (1 + 1e-12):
            raise ValueError(f"point ({x}, {y}) m lies outside the plate")
        ex = min(int(np.floor(x / self.a)), self.nx - 1)
        ey = min(int(np.floor((y + 0.5 * self.width) / self.b)), self.ny - 1)
        s = (x - ex * self.a) / self.a
        t = (y + 0.5 * self.width - ey * self.b) / self.b
        return ex + self.nx * ey, float(np.clip(s, 0, 1)), float(np.clip(t, 0, 1))

    @property
    def tip_point(self):
        """(element, s, t) of the free-edge midpoint (span = length, across = 0)."""
        return self.locate(self.length, 0.0)

    @cached_property
    def root_nodes(self) -> np.ndarray:
        """Nodes on the root edge (x = 0)."""
        return np.arange(self.ny + 1) * (self.nx + 1)

    # numbering ---------------------------------------------------------------
    @property
    def n_thermal_dofs(self) -> int:
        """Thermal dofs of the linear (T0, T1) model; nf * n_nodes for nf through-thickness fields."""
        return 2 * self.n_nodes

    @property
    def n_structural_dofs(self) -> int:
        return 6 * self.n_nodes

    @cached_property
    def thermal_element_dofs(self) -> np.ndarray:
        """(n_elements, 8): local order (T0, T1) at corner 0, then corner 1, ..."""
        return self.thermal_dofs(2)

    def thermal_dofs(self, nf: int) -> np.ndarray:
        """(n_elements, 4 nf): the element dofs of nf through-thickness fields per node, local order
        field 0..nf-1 at corner 0, then corner 1, ..."""
        c = self.connectivity.astype(np.int64)
        return (nf * c[:, :, None] + np.arange(nf)[None, None, :]).reshape(self.n_elements, 4 * nf)

    @cached_property
    def structural_element_dofs(self) -> np.ndarray:
        """(n_elements, 24): local order (w, w_x, w_y, w_xy, u, v) at corner 0, then 1, ..."""
        c = self.connectivity.astype(np.int64)
        return (6 * c[:, :, None] + np.arange(6)[None, None, :]).reshape(self.n_elements, 24)

    def bilinear_weights(self, s: float, t: float) -> np.ndarray:
        """Corner weights of the bilinear interpolation at (s, t)."""
        return np.array([(1 - s) * (1 - t), s * (1 - t), s * t, (1 - s) * t])
