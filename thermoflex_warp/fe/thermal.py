"""Plate thermal model: T0 (mean) and T1 (through-thickness gradient) fields.

Semi-discrete form of DESIGN.md section 2 (Temperature) for all plates together:

    C dT/dt + F(T, t) = 0,   F = K T - f_root + r_rad(T, q_abs(t))

with C the capacity and K the conduction (+ k_z, + root conductance) matrices, assembled
once; r_rad the face radiation minus the absorbed fluxes, and its tangent, re-assembled by
Warp kernels (fixed pattern, gather) at every Newton iteration.  See docs/thermal.md.
"""
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import warp as wp

from . import linalg
from .assembly import FixedPattern
from ..kernels import thermal as kth
from .mesh import PlateMesh
from ..laminate import Section, StackThermal
from ..timing import timed



@dataclass(frozen=True)
class ThroughThickness:
    """Per-plate through-thickness data [SI] (``PlateThermal.section``): the stack's thickness, its
    face emissivities and its thermal model (laminate.StackThermal)."""

    h: float
    eps_top: float
    eps_bottom: float
    stack: StackThermal
    section: Section

    @property
    def areal_capacity(self) -> float:
        """int rho c dz [J/(m^2 K)]."""
        return self.section.areal_capacity

    def gradient_time_constant(self, T_top=None, T_bottom=None) -> float:
        """tau1 of the linear model's gradient T1 = int rho c z^2 dz / (h^2 / sum h_k / k_z,k + h^2 sigma
        (eps_t T_t^3 + eps_b T_b^3)) [s] (radiation off if T None); rho c h^2 / (12 (k_z + h sigma
        (eps_t T_t^3 + eps_b T_b^3))) for one isotropic layer."""
        return self.section.gradient_time_constant(self.eps_top, self.eps_bottom, T_top, T_bottom)


class PlateThermal:
    """Thermal operators of one plate on its mesh (device arrays + host CSR)."""

    def __init__(self, mesh: PlateMesh, plate, section: Section, hub_temperature: float, device="cpu",
                 stack: StackThermal = None):
        """``section`` the plate's laminate.Section; ``stack`` its through-thickness model
        (default the linear T0/T1 one)."""
        self.mesh = mesh
        self.device = device
        section = Section.coerce(section, getattr(plate, "thickness", None))
        stack = stack if stack is not None else section.thermal_model("linear")
        self.stack = stack
        self.nf = nf = stack.nf
        self.section = ThroughThickness(h=float(section.h), eps_top=float(plate.top_emissivity),
                                        eps_bottom=float(plate.bottom_emissivity), stack=stack, section=section)
        p = kth.ThermalProps()
        p.a, p.b, p.nf = mesh.a, mesh.b, nf
        p.eps_top, p.eps_bottom = self.section.eps_top, self.section.eps_bottom
        p.root_conductance = float(plate.root_conductance)
        p.hub_temperature = float(hub_temperature)
        p.nx = mesh.nx
        self.props = p
        zmat = np.stack([stack.capacity, *stack.conductance, stack.gz])
        zvec = np.stack([stack.top, stack.bottom, stack.mean])
        self.zmat = wp.array(np.ascontiguousarray(zmat), dtype=wp.float64, device=device)
        self.zvec = wp.array(np.ascontiguousarray(zvec), dtype=wp.float64, device=device)
        st, w = mesh.quadrature
        self.qp = wp.array(st, dtype=wp.float64, device=device)
        self.qw = wp.array(w, dtype=wp.float64, device=device)
        self.conn = wp.array(mesh.connectivity, dtype=wp.int32, device=device)
        self.element_dofs = mesh.thermal_dofs(nf)
        self.pattern = FixedPattern(self.element_dofs, nf * mesh.n_nodes, device=device)
        ne = mesh.n_elements
        self.C, self.K, self.f_root = self.assemble_constant()
        self._re = wp.zeros((ne, 4 * nf), dtype=wp.float64, device=device)
        self._Je = wp.zeros((ne, 4 * nf, 4 * nf), dtype=wp.float64, device=device)
        self._T = wp.zeros(nf * mesh.n_nodes, dtype=wp.float64, device=device)

    def assemble_constant(self):
        """(C, K host CSR, f_root) from the element kernel and the gather (pattern built once)."""
        Ce, Ke, fe = self._constant_elements()
        return self.pattern.matrix(Ce), self.pattern.matrix(Ke), self.pattern.vector(fe)

    def _constant_elements(self):
        """Device element blocks (C_e, K_e, f_e) of the constant operators."""
        ne, nf = self.mesh.n_elements, self.nf
        Ce = wp.zeros((ne, 4 * nf, 4 * nf), dtype=wp.float64, device=self.device)
        Ke = wp.zeros((ne, 4 * nf, 4 * nf), dtype=wp.float64, device=self.device)
        fe = wp.zeros((ne, 4 * nf), dtype=wp.float64, device=self.device)
        kth.launch_constant(self.qp, self.qw, self.zmat, self.zvec, self.props, Ce, Ke, fe, self.device)
        return Ce, Ke, fe

    def assemble_constant_device(self):
        """(C, K) as warp.sparse BSR matrices of nf x nf nodal blocks on the device and f_root as a
        device array: :meth:`assemble_constant` without the host copies (FixedPattern.block_gather)."""
        Ce, Ke, fe = self._constant_elements()
        g = self.pattern.block_gather(self.nf)
        return g.matrix(Ce), g.matrix(Ke), wp.clone(self.pattern.vector_values(fe))

    @property
    def n_dofs(self) -> int:
        return self.nf * self.mesh.n_nodes

    def radiation(self, T: np.ndarray, flux: wp.array):
        """(r_rad (n,), J_rad CSR) for the host temperature vector T and device fluxes (6, nq, ne)."""
        with timed("assembly"):
            self._T.assign(np.ascontiguousarray(T, dtype=np.float64))
            kth.launch_radiation(self.conn, self._T, flux, self.qp, self.qw, self.zvec, self.props, self._re,
                                 self._Je, self.device)
        return self.pattern.vector(self._re), self.pattern.matrix(self._Je)

    def radiation_device(self, T: wp.array, flux: wp.array, r_out: wp.array, J_out: wp.array):
        """Device form of :meth:`radiation`: T a device array; the assembled residual goes to r_out
        (n,) and the tangent's CSR values (pattern order) to J_out (nnz,)."""
        kth.launch_radiation(self.conn, T, flux, self.qp, self.qw, self.zvec, self.props, self._re, self._Je,
                             self.device)
        self.pattern.vector_values(self._re, r_out)
        self.pattern.matrix_values(self._Je, J_out)

    def nodal(self, T: np.ndarray) -> np.ndarray:
        """The plate's fields as (n_nodes, nf)."""
        return np.asarray(T).reshape(self.mesh.n_nodes, self.nf)

    def face_temperatures(self, T: np.ndarray):
        """Nodal (T_top, T_bottom) [K]."""
        return self.stack.faces(self.nodal(T))

    def mean_and_gradient(self, T: np.ndarray):
        """Nodal (T0 [K], T1 [K/m]): the mean and the least-squares linear gradient through the
        thickness ((T0, T1) themselves in the linear model)."""
        if self.stack.kind == "linear":
            Tn = self.nodal(T)
            return Tn[:, 0].copy(), Tn[:, 1].copy()
        return self.stack.mean_and_gradient(self.nodal(T))

    def at_point(self, T: np.ndarray, nodes, weights):
        """(T0, T_top - T_bottom, T_top, T_bottom) [K] at a point of the plate, from its element's corner
        ``nodes`` and their bilinear ``weights`` (the mean of a layered profile for T0)."""
        Tn = weights @ self.nodal(T)[nodes]                  # the point's fields (nf,)
        if self.stack.kind == "linear":
            T0, T1 = float(Tn[0]), float(Tn[1])
            hh = 0.5 * self.section.h
            return T0, self.section.h * T1, T0 + hh * T1, T0 - hh * T1
        top, bot = float(Tn @ self.stack.top), float(Tn @ self.stack.bottom)
        return float(Tn @ self.stack.mean), float(Tn @ (self.stack.top - self.stack.bottom)), top, bot

    def uniform(self, T0: float) -> np.ndarray:
        """The fields of a uniform temperature T0 [K]."""
        return np.tile(T0 * self.stack.uniform, self.mesh.n_nodes)


class ThermalSystem:
    """All plates' thermal fields as one block-diagonal system."""

    def __init__(self, plates):
        self.plates = list(plates)
        sizes = [p.n_dofs for p in self.plates]
        self.offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        self.n_dofs = int(self.offsets[-1])
        self.C = sp.block_diag([p.C for p in self.plates], format="csr")
        self.K = sp.block_diag([p.K for p in self.plates], format="csr")
        self.f_root = np.concatenate([p.f_root for p in self.plates])

    def split(self, T: np.ndarray):
        return [T[self.offsets[i]:self.offsets[i + 1]] for i in range(len(self.plates))]

    def residual_tangent(self, T: np.ndarray, fluxes):
        """F(T) = K T - f_root + r_rad and dF/dT for the per-plate device flux arrays."""
        rs, Js = [], []
        for p, Tp, q in zip(self.plates, self.split(T), fluxes):
            r, J = p.radiation(Tp, q)
            rs.append(r)
            Js.append(J)
        F = self.K @ T - self.f_root + np.concatenate(rs)
        Jt = self.K + (Js[0] if len(Js) == 1 else sp.block_diag(Js, format="csr"))
        return F, Jt.tocsr()

    def scale(self) -> np.ndarray:
        """Per-dof factor that turns a dof change into a face-temperature change [K]: 1 for T0, h/2 for
        T1 (linear model); 1 for the layered model's interface temperatures."""
        return np.concatenate([np.tile(p.stack.scale, p.mesh.n_nodes) for p in self.plates])

    def temperature_dofs(self) -> np.ndarray:
        """Per dof: True where the dof is a temperature [K] (T0, an interface temperature), False for a
        gradient (T1)."""
        return np.concatenate([np.tile(p.stack.uniform > 0, p.mesh.n_nodes) for p in self.plates])

    def initial(self, T0: float) -> np.ndarray:
        """Uniform T0 (zero gradient)."""
        return np.concatenate([p.uniform(T0) for p in self.plates])

    def _levels(self, T, temp):
        """|temperature| of each dof's node (T0 of the linear model; the dof itself if a temperature)."""
        out = np.empty_like(T)
        for p, lo, hi in zip(self.plates, self.offsets[:-1], self.offsets[1:]):
            Tn = np.abs(p.nodal(T[lo:hi]))
            base = Tn[:, 0:1] if p.stack.kind == "linear" else Tn
            out[lo:hi] = np.broadcast_to(base, Tn.shape).ravel()
        return out

    def solve_steady(self, fluxes, T_guess: np.ndarray, tol=1e-11, max_iter=60) -> np.ndarray:
        """Steady temperatures F(T) = 0 for frozen fluxes, by Newton from T_guess: converged when the
        face-temperature change is below ``tol`` relative, or when it stops shrinking below 1e-8
        relative (the round-off floor of a stiff stack: thin metal faces of a layered sandwich give
        through-thickness conductances ~1e5 times the radiative ones)."""
        T = np.array(T_guess, dtype=float)
        scale = self.scale()
        temp = self.temperature_dofs()
        prev = np.inf
        for _ in range(max_iter):
            # each dof's temperature level: its own value (a temperature) or its node's mean (a gradient)
            Tlevel = self._levels(T, temp)
            F, J = self.residual_tangent(T, fluxes)
            dT = linalg.solve(J, -F)
            if not np.all(np.isfinite(dT)):
                raise RuntimeError("steady thermal solve failed: singular tangent (no radiation and no root sink?)")
            # damp steps that would take a temperature below 10 % of its value (T^4 radiation)
            lim = np.min(np.where(scale * dT < 0, 0.9 * Tlevel / np.maximum(np.abs(dT * scale), 1e-300), 1.0))
            T += min(1.0, lim) * dT
            change, level = np.max(np.abs(scale * dT)), max(np.max(np.abs(T[temp])), 1.0)
            if change <= tol * level or (change <= 1e-8 * level and change > 0.5 * prev):
                return T
            prev = change
        raise RuntimeError(f"steady thermal solve did not converge in {max_iter} Newton iterations")
