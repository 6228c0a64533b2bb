"""Finite-element operators of a hinged wing: panels (one PlateFE each) joined edge to edge.

Panel k's inboard edge (x = 0) meets panel k-1's outboard edge (x = L) node by node (the panels
of a wing share their width and the elements across).  At a joint the displacement and the
in-plane motion are continuous, so the nodes of the two edges share w, w_y (its derivative along
the edge), u and v; a latched joint shares the slope across the edge too (w_x and w_xy: the two
panels are one plate there), a line hinge does not: the rotation about the hinge line, the jump

    d(y) = w_x^k(0, y) - w_x^(k-1)(L, y)      (w_x of the inboard panel k-1, or 0 at the yoke)

is free, resisted by a rotational spring and damper spread evenly over the width W,

    E_hinge = 1/2 int (k_h / W) d(y)^2 dy,     P_hinge = int (c_h / W) d(y) d'(y) dy,

so that a uniform rotation d gives the moment k_h d [N m].  d(y) is interpolated along the edge by
the same cubic Hermite functions as w_x in the BFS element (nodal values w_x, slopes w_xy), so the
hinge energy is exact for the discretised field (4-point Gauss on each edge segment).

The wing's dofs (``n``, all free) number panel 0's free dofs first, then for each further panel its
dofs not shared with the previous one.  ``gathers()[k]`` maps panel k's full dofs to the wing's (-1:
held at the root).  Operators: K = sum_k T_k^T K_k T_k + K_hinge, M and Ms likewise, D_hinge the
hinges' damping; thermal loads and geometric stiffness per panel, scattered the same way.  A
one-panel wing whose root is latched is a PlateFE (the clamped plate), not a WingFE.
"""
import numpy as np
import scipy.sparse as sp
import warp as wp

from .mesh import gauss_unit
from .plate import PlateFE, hermite_np

#: nodal components shared by the two edges of every joint (w, w_y, u, v); a latched joint adds (w_x, w_xy)
SHARED = (0, 2, 4, 5)
LATCHED = (0, 1, 2, 3, 4, 5)


def hinge_segment_matrix(b):
    """int_0^b h h^T dy for the cubic Hermite interpolation of d(y) on an edge segment of length b [m],
    local dofs (d_j, d'_j, d_j+1, d'_j+1) (d' = w_xy, the slope along the edge), and int_0^b h dy."""
    t, w = gauss_unit(4)
    H = np.array([[hermite_np(ti, b, i, d) for i in (0, 1) for d in (0, 1)] for ti in t])     # (4 points, 4)
    return b * (H.T * w) @ H, b * (w @ H)


class WingFE:
    """The operators of a wing of ``panels`` (PlateFE, inboard first: panel 0 with support "clamped"
    or "hinged", the others "none") and their inboard ``joints`` (config.wings.JointSection)."""

    #: a wing's operators (FlexiblePlate.is_wing), not a plate's
    is_wing = True

    def __init__(self, panels, joints, root):
        self.panels = list(panels)
        self.joints = list(joints)
        p0 = self.panels[0]
        self.device = p0.device
        self.quadrature, self.nq = p0.quadrature, p0.nq
        self.C_BP = np.asarray(p0.C_BP, dtype=float)
        self.root = np.asarray(root, dtype=float)
        self.coupled = any(p.coupled for p in self.panels)
        self.width = float(p0.mesh.width)
        g0 = np.full(p0.n, -1, dtype=np.int64)
        g0[p0.free] = np.arange(p0.free.size)
        gathers, n = [g0], int(p0.free.size)
        for k in range(1, len(self.panels)):
            prev, cur = self.panels[k - 1], self.panels[k]
            if cur.mesh.ny != prev.mesh.ny or abs(cur.mesh.width - prev.mesh.width) > 1e-12 * self.width:
                raise ValueError(f"panel {k}: width / elements across differ from panel {k - 1}")
            g = np.full(cur.n, -1, dtype=np.int64)
            inner = cur.mesh.root_nodes
            outer = prev.mesh.root_nodes + prev.mesh.nx          # the outboard edge x = L
            for c in (LATCHED if self.joints[k].latched else SHARED):
                g[6 * inner + c] = gathers[-1][6 * outer + c]
            new = np.flatnonzero(g < 0)
            g[new] = n + np.arange(new.size)
            n += new.size
            gathers.append(g)
        self._gathers = gathers
        self.n = n
        self.free = np.arange(n)
        self.T = [sp.csr_matrix((np.ones(int((g >= 0).sum())), (np.flatnonzero(g >= 0), g[g >= 0])),
                                shape=(g.size, n)) for g in gathers]
        self.direction = np.zeros(n, dtype=int)
        for g, p in zip(gathers, self.panels):
            self.direction[g[g >= 0]] = p.direction[g >= 0]
        self.K_elastic = self.scatter_matrix([p.K for p in self.panels])
        self.Ms = self.scatter_matrix([p.Ms for p in self.panels])
        self.M = self.scatter_matrix([p.M for p in self.panels])
        self.moments = sum(p.moments @ T for p, T in zip(self.panels, self.T))
        self.K_hinge, self.D_hinge, self.hinge_rows = self._hinges()
        self.K = (self.K_elastic + self.K_hinge).tocsr()
        self.n_elements = sum(p.n_elements for p in self.panels)
        self._elem_off = np.concatenate([[0], np.cumsum([p.n_elements for p in self.panels])]).astype(int)

    # ------------------------------------------------------------------ numbering
    def gathers(self):
        """Per panel: the wing dof of each of its full dofs (-1: held at the root)."""
        return self._gathers

    def scatter_matrix(self, mats):
        """sum_k T_k^T A_k T_k of per-panel full-numbering matrices."""
        return sum((T.T @ sp.csr_matrix(A) @ T for T, A in zip(self.T, mats)), sp.csr_matrix((self.n, self.n))).tocsr()

    def scatter_vector(self, vecs):
        """sum_k T_k^T f_k of per-panel full-numbering vectors."""
        out = np.zeros(self.n)
        for g, f in zip(self._gathers, vecs):
            keep = g >= 0
            np.add.at(out, g[keep], np.asarray(f)[keep])
        return out

    def panel_values(self, U):
        """Per panel: its full nodal dof vector from the wing's dof vector U (0 where held)."""
        U = np.asarray(U)
        return [np.where(g >= 0, U[np.maximum(g, 0)], 0.0) for g in self._gathers]

    def _hinges(self):
        """(K_hinge, D_hinge, rows): the line hinges' stiffness and damping matrices (wing dofs) and,
        per joint, the row r_k with r_k . U = int d(y) dy [rad m] (the spring moment is (k_h / W) r_k . U)."""
        n = self.n
        Ks, Ds, rows = sp.csr_matrix((n, n)), sp.csr_matrix((n, n)), []
        for k, joint in enumerate(self.joints):
            cur = self.panels[k]
            m = cur.mesh
            if joint.latched:
                rows.append(None)
                continue
            ny, b = m.ny, m.b
            He, he = hinge_segment_matrix(b)
            gk = self._gathers[k]
            inner = m.root_nodes
            if k > 0:
                prev = self.panels[k - 1]
                outer = prev.mesh.root_nodes + prev.mesh.nx
                gp = self._gathers[k - 1]
            I, J, V = [], [], []
            r = np.zeros(n)
            for j in range(ny):
                terms = []            # (local dof, wing index, sign)
                for a, (node_j, comp) in enumerate(((j, 1), (j, 3), (j + 1, 1), (j + 1, 3))):
                    terms.append((a, gk[6 * inner[node_j] + comp], 1.0))
                    if k > 0:
                        terms.append((a, gp[6 * outer[node_j] + comp], -1.0))
                for a, ia, sa in terms:
                    r[ia] += sa * he[a]
                    for c, ic, sc in terms:
                        I.append(ia)
                        J.append(ic)
                        V.append(sa * sc * He[a, c])
            G = sp.csr_matrix((V, (I, J)), shape=(n, n))
            Ks = Ks + (float(joint.hinge_stiffness) / self.width) * G
            if joint.hinge_damping:
                Ds = Ds + (float(joint.hinge_damping) / self.width) * G
            rows.append(r)
        return Ks.tocsr(), Ds.tocsr(), rows

    # ------------------------------------------------------------------ PlateFE's interface
    @property
    def mass(self) -> float:
        return sum(p.mass for p in self.panels)

    def reduce(self, A):
        """The wing's matrices are on its free dofs already."""
        return A

    def free_groups(self):
        return np.flatnonzero(self.direction == 2), np.flatnonzero(self.direction != 2)

    def clamped_modes(self, count=6):
        """The wing's lowest modes on its root support (hinges as springs): PlateFE's eigen solve."""
        return PlateFE.clamped_modes(self, count)

    def thermal_load(self, T_panels) -> np.ndarray:
        """Wing-dof load of the panels' thermal fields (one per panel; sets each panel's N_T)."""
        return self.scatter_vector([p.thermal_load(T) for p, T in zip(self.panels, T_panels)])

    def thermal_load_device(self, T_panels) -> wp.array:
        """The same from device fields (the panels' loads cross to the host to be scattered)."""
        f = self.scatter_vector([p.thermal_load_device(T).numpy() for p, T in zip(self.panels, T_panels)])
        return wp.array(f, dtype=wp.float64, device=self.device)

    def membrane_resultants(self, U, thermal=True) -> wp.array:
        """Per-point resultants (n_elements of all panels, nq, 3) of the wing dofs U (panel by panel)."""
        parts = [p.membrane_resultants(Uk, thermal).numpy() for p, Uk in zip(self.panels, self.panel_values(U))]
        return wp.array(np.concatenate(parts), dtype=wp.float64, device=self.device)

    def geometric_stiffness(self, N, element_constant=False, free=False) -> sp.csr_matrix:
        """Kg (wing dofs) of the resultants N (n_elements of all panels, nq, 3), panel by panel
        (``free``: PlateFE's flag; the wing's dofs are its free dofs already)."""
        N = N.numpy() if isinstance(N, wp.array) else np.asarray(N)
        off = self._elem_off
        return self.scatter_matrix([p.geometric_stiffness(np.ascontiguousarray(N[off[k]:off[k + 1]]), element_constant)
                                    for k, p in enumerate(self.panels)])
