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
from ..constants import SIGMA
from .assembly import FixedPattern
from ..kernels import thermal as kth
from .mesh import PlateMesh
from ..timing import timed



@dataclass(frozen=True)
class ThroughThickness:
    """Per-plate through-thickness data [SI] (``PlateThermal.section``)."""

    h: float
    rho_c: float
    k: float
    k_z: float
    eps_top: float
    eps_bottom: float

    @property
    def areal_capacity(self) -> float:
        """rho c h [J/(m^2 K)]."""
        return self.rho_c * self.h

    def gradient_time_constant(self, T_top=None, T_bottom=None) -> float:
        """tau1 = rho c h^2 / (12 (k_z + h sigma (eps_t T_t^3 + eps_b T_b^3))) [s] (radiation off if T None)."""
        rad = 0.0
        if T_top is not None:
            rad = self.h * SIGMA * (self.eps_top * T_top ** 3 + self.eps_bottom * T_bottom ** 3)
        return self.rho_c * self.h ** 2 / (12.0 * (self.k_z + rad))


class PlateThermal:
    """Thermal operators of one plate on its mesh (device arrays + host CSR)."""

    def __init__(self, mesh: PlateMesh, plate, material, hub_temperature: float, device="cpu"):
        self.mesh = mesh
        self.device = device
        self.section = ThroughThickness(
            h=float(plate.thickness), rho_c=float(material.density * material.specific_heat),
            k=float(material.conductivity), k_z=float(material.conductivity_z),
            eps_top=float(plate.top_emissivity), eps_bottom=float(plate.bottom_emissivity))
        p = kth.ThermalProps()
        p.a, p.b, p.h = mesh.a, mesh.b, self.section.h
        p.rho_c, p.k, p.k_z = self.section.rho_c, self.section.k, self.section.k_z
        p.eps_top, p.eps_bottom = self.section.eps_top, self.section.eps_bottom
        p.root_conductance = float(plate.root_conductance)
        p.hub_temperature = float(hub_temperature)
        p.nx = mesh.nx
        self.props = p
        st, w = mesh.quadrature
        self.qp = wp.array(st, dtype=wp.float64, device=device)
        self.qw = wp.array(w, dtype=wp.float64, device=device)
        self.conn = wp.array(mesh.connectivity, dtype=wp.int32, device=device)
        self.pattern = FixedPattern(mesh.thermal_element_dofs, mesh.n_thermal_dofs, device=device)
        ne = mesh.n_elements
        self.C, self.K, self.f_root = self.assemble_constant()
        self._re = wp.zeros((ne, 8), dtype=wp.float64, device=device)
        self._Je = wp.zeros((ne, 8, 8), dtype=wp.float64, device=device)
        self._T = wp.zeros(mesh.n_thermal_dofs, dtype=wp.float64, device=device)

    def assemble_constant(self):
        """(C, K host CSR, f_root) from the element kernel and the gather (pattern built once)."""
        ne = self.mesh.n_elements
        Ce = wp.zeros((ne, 8, 8), dtype=wp.float64, device=self.device)
        Ke = wp.zeros((ne, 8, 8), dtype=wp.float64, device=self.device)
        fe = wp.zeros((ne, 8), dtype=wp.float64, device=self.device)
        kth.launch_constant(self.qp, self.qw, self.props, Ce, Ke, fe, self.device)
        return self.pattern.matrix(Ce), self.pattern.matrix(Ke), self.pattern.vector(fe)

    @property
    def n_dofs(self) -> int:
        return self.mesh.n_thermal_dofs

    def radiation(self, T: np.ndarray, flux: wp.array):
        """(r_rad (n,), J_rad CSR) for the host temperature vector T and device fluxes (6, nq, ne)."""
        with timed("assembly"):
            self._T.assign(np.ascontiguousarray(T, dtype=np.float64))
            kth.launch_radiation(self.conn, self._T, flux, self.qp, self.qw, self.props, self._re, self._Je,
                                 self.device)
        return self.pattern.vector(self._re), self.pattern.matrix(self._Je)

    def radiation_device(self, T: wp.array, flux: wp.array, r_out: wp.array, J_out: wp.array):
        """Device form of :meth:`radiation`: T a device array; the assembled residual goes to r_out
        (n,) and the tangent's CSR values (pattern order) to J_out (nnz,)."""
        kth.launch_radiation(self.conn, T, flux, self.qp, self.qw, self.props, self._re, self._Je, self.device)
        self.pattern.vector_values(self._re, r_out)
        self.pattern.matrix_values(self._Je, J_out)

    def face_temperatures(self, T: np.ndarray):
        """Nodal (T_top, T_bottom) [K]."""
        T0, T1 = T[0::2], T[1::2]
        hh = 0.5 * self.section.h
        return T0 + hh * T1, T0 - hh * T1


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
        """Per-dof factor that turns a dof change into a face-temperature change [K]: 1 for T0, h/2 for T1."""
        return np.concatenate([np.tile([1.0, 0.5 * p.section.h], p.mesh.n_nodes) for p in self.plates])

    def initial(self, T0: float) -> np.ndarray:
        """Uniform T0, zero T1."""
        T = np.zeros(self.n_dofs)
        for i in range(len(self.plates)):
            T[self.offsets[i]:self.offsets[i + 1]:2] = T0
        return T

    def solve_steady(self, fluxes, T_guess: np.ndarray, tol=1e-11, max_iter=60) -> np.ndarray:
        """Steady temperatures F(T) = 0 for frozen fluxes, by Newton from T_guess."""
        T = np.array(T_guess, dtype=float)
        scale = self.scale()
        for _ in range(max_iter):
            F, J = self.residual_tangent(T, fluxes)
            dT = linalg.solve(J, -F)
            if not np.all(np.isfinite(dT)):
                raise RuntimeError("steady thermal solve failed: singular tangent (no radiation and no root sink?)")
            # damp steps that would take a temperature below 10 % of its value (T^4 radiation)
            lim = np.min(np.where(scale * dT < 0, 0.9 * np.abs(T[0::2]).repeat(2) / np.maximum(np.abs(dT * scale), 1e-300), 1.0))
            T += min(1.0, lim) * dT
            if np.max(np.abs(scale * dT)) <= tol * max(np.max(np.abs(T[0::2])), 1.0):
                return T
        raise RuntimeError(f"steady thermal solve did not converge in {max_iter} Newton iterations")
