"""Environmental heating of the plates: environment(t) + the flux kernel launch.

Which normal and attitude the heating sees (DESIGN.md section 2):

| model           | attitude                 | normal                 |
| uncoupled       | nominal                  | undeformed             |
| rigid-thermal   | computed                 | undeformed             |
| full            | computed                 | deformed (BFS slopes)  |

``environment.albedo_model``: "cosine" (F(gamma) max(r_hat.s, 0), the default) or "exact" (the
integral over the visible sunlit cap per point and face, docs/environment.md).

With ``[environment] self_shadowing = true`` the Model attaches its
:class:`~thermoflex_warp.environment.shadow.SelfShadow` to each PlateHeating (:meth:`PlateHeating.attach_shadow`):
the solar components of both the element and the point fluxes are then multiplied by the sunlit
indicator of a ray cast toward the sun, the albedo and IR components by the unhidden share of
the Earth view (rays toward the Earth disc); the Model refits the shadow mesh in ``Model.heating``.
"""
import numpy as np
import warp as wp

from ..constants import ALBEDO_MODELS, COUPLING_MODELS, FACE_FLUX_NAMES
from ..kernels import heating as kh
from ..fe.mesh import PlateMesh
from ..timing import timed
from ..warp_setup import host_copy



def heating_view(model: str, A_nominal: np.ndarray, A_computed: np.ndarray):
    """(attitude matrix the heating sees, use the deformed normal) for a coupling model."""
    if model == "uncoupled":
        return A_nominal, False
    if model == "rigid-thermal":
        return A_computed, False
    if model == "full":
        return A_computed, True
    raise ValueError(f"coupling.model = {model!r}: allowed {', '.join(COUPLING_MODELS)}")


class PlateHeating:
    """Absorbed fluxes on one plate's quadrature points and at chosen points (device arrays)."""

    def __init__(self, mesh: PlateMesh, plate, environment, device="cpu", points=()):
        self.mesh = mesh
        self.device = device
        on = set(environment.fluxes)
        self.S = float(environment.solar_flux) if "solar" in on else 0.0
        self.albedo = float(environment.albedo * environment.solar_flux) if "albedo" in on else 0.0
        self.ir = float(environment.earth_ir) if "earth_ir" in on else 0.0
        model = getattr(environment, "albedo_model", "cosine")
        if model not in ALBEDO_MODELS:
            raise ValueError(f"environment.albedo_model = {model!r}: allowed {', '.join(ALBEDO_MODELS)}")
        self.albedo_exact = int(model == "exact")
        eta = float(plate.electrical_efficiency)
        top_cells = plate.cell_face == "top"
        self.surface = dict(alpha_top=float(plate.top_absorptivity), alpha_bottom=float(plate.bottom_absorptivity),
                            eps_top=float(plate.top_emissivity), eps_bottom=float(plate.bottom_emissivity),
                            eta_top=eta if top_cells else 0.0, eta_bottom=0.0 if top_cells else eta)
        st, _ = mesh.quadrature
        self.conn = wp.array(mesh.connectivity, dtype=wp.int32, device=device)
        self.qp = wp.array(st, dtype=wp.float64, device=device)
        self.flux = wp.zeros((kh.NFLUX, st.shape[0], mesh.n_elements), dtype=wp.float64, device=device)
        self.zero_slopes = wp.zeros((mesh.n_nodes, 4), dtype=wp.float64, device=device)
        self.shadow, self.shadow_index = None, None
        self.set_points(points)

    def attach_shadow(self, shadow, index):
        """Shade the solar, albedo and IR fluxes by ``shadow`` (a SelfShadow), this plate being its plate ``index``."""
        self.shadow, self.shadow_index = shadow, int(index)

    def _shading(self, params):
        """(cast sun rays, Earth rays a point) for these parameters, or None: nothing to shade."""
        if self.shadow is None:
            return None
        solar = params.solar_flux * params.f_sun > 0.0
        earth = self.shadow.earth_samples if (params.albedo_flux > 0.0 or params.ir_flux > 0.0) else 0
        return (solar, earth) if (solar or earth) else None

    def set_points(self, points):
        """Points (element, s, t) where point_fluxes() evaluates (e.g. the tip)."""
        pts = list(points) or [self.mesh.tip_point]
        self.n_points = len(pts)
        self._pe = wp.array(np.array([p[0] for p in pts], dtype=np.int32), dtype=wp.int32, device=self.device)
        self._pst = wp.array(np.array([[p[1], p[2]] for p in pts], dtype=np.float64), dtype=wp.float64,
                             device=self.device)
        self._pout = wp.zeros((len(pts), kh.NFLUX), dtype=wp.float64, device=self.device)

    def params(self, env, A: np.ndarray, deformed: bool) -> kh.HeatingParams:
        """Kernel parameters for an :class:`~thermoflex_warp.environment.orbit.Environment` and hub attitude A."""
        R = np.asarray(A) @ self.mesh.C_BP
        return kh.make_params(R=R, sun=env.sun, nadir=-np.asarray(env.r_hat), f_sun=env.f_sun,
                              albedo_factor=env.albedo_factor, H=env.H, solar_flux=self.S,
                              albedo_flux=self.albedo, ir_flux=self.ir, deformed=int(deformed),
                              albedo_exact=self.albedo_exact, **self.surface)

    def element_fluxes(self, params, slopes=None) -> wp.array:
        """Fluxes at every quadrature point, device array (6, nq, n_elements) [W/m^2] (element index
        fastest, for coalesced stores; :meth:`host_fluxes` gives the (n_elements, nq, 6) view)."""
        with timed("heating"):
            kh.launch_element_fluxes(self.conn, self.qp, self.zero_slopes if slopes is None else slopes,
                                     self.mesh.a, self.mesh.b, params, self.flux, self.device)
            shading = self._shading(params)
            if shading is not None:
                self.shadow.shade_elements(self.shadow_index, self, params, slopes, flux=self.flux,
                                           solar=shading[0], earth_samples=shading[1])
        return self.flux

    @staticmethod
    def host_fluxes(flux: wp.array) -> np.ndarray:
        """Host copy of a device flux array in (n_elements, nq, 6) order [W/m^2]."""
        return np.ascontiguousarray(np.transpose(flux.numpy(), (2, 1, 0)))

    def point_fluxes(self, params, slopes=None) -> np.ndarray:
        """Fluxes at the chosen points, host array (n_points, 6) [W/m^2]."""
        kh.launch_point_fluxes(self.conn, self._pe, self._pst, self.zero_slopes if slopes is None else slopes,
                               self.mesh.a, self.mesh.b, params, self._pout, self.device)
        shading = self._shading(params)
        if shading is not None:
            self.shadow.shade_points(self.shadow_index, self, params, slopes, flux=self._pout,
                                     solar=shading[0], earth_samples=shading[1])
        return host_copy(self._pout)
