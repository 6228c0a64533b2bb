"""CPU and CUDA agree to about 1e-10 (relative, float64) on a short run (DESIGN.md section 4)."""
import numpy as np

from thermoflex_warp.simulation import Simulation
from thermoflex_warp import load_case

from conftest import requires_cuda


@requires_cuda
def test_cuda_thermal_run_matches_cpu():
    """Same kernels, same gather order: a thermal-only run over an eclipse exit matches to 1e-10."""
    case = load_case("leo-solar-array").override({"plate.0.mesh": [8, 4], "solver.thermal_dt": 20.0,
                                                  "orbit.phase_deg": 230.0, "solver.t_end": 1200.0})
    r = {d: Simulation(case, device=d, thermal_only=True).run(progress=False) for d in ("cpu", "cuda:0")}
    for name in ("tip_temperature_mean", "tip_temperature_difference", "tip_flux_solar", "tip_flux_albedo",
                 "tip_flux_ir", "temperature_max", "illumination"):
        a, b = r["cpu"][name], r["cuda:0"][name]
        scale = max(np.max(np.abs(a)), 1e-300)
        assert np.max(np.abs(a - b)) <= 1e-10 * scale, name
