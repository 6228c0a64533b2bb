"""Timing of the self-shadowing ray cast (kernels/shadow.py) at fine meshes, on one device.

    PYTHONPATH=. python bench/shadow.py [--device cpu] [--sizes 160x80,224x112,320x160] [--json]
    PYTHONPATH=. python bench/shadow.py --earth-error     # the Earth-view estimate's error table (docs/shading.md)

The scene is the aluminium-plate case's: the hub box 1.2 m, one 2 m x 1 m plate on the hub's +x
face with its top face to zenith (hub -z), bent to w = kappa x^2 / 2 (kappa = 0.01 1/m, the mesh
refit to it).  Two sun directions: the one of that case at orbit phase 60 deg, hub axes
(-0.814, -0.342, -0.470), where the hub hides ~45 % of the plate (rays that hit the box, and
rays that pass it), and one where nothing is hidden ((0.3, 0.1, -0.95): every ray misses).
Reports per mesh: elements, quadrature points, triangles; the wp.Mesh build, one refit (node
update kernel + BVH refit), one ray-cast launch with the solar multiplication (best of
``--repeat``), one launch of the Earth-view rays alone (``earth_view_samples`` = 64 a point, with
the albedo / IR multiplication), and the heating kernel on the same mesh in the same run for scale.
"""
import argparse
import json
import time
from types import SimpleNamespace as NS

import numpy as np
import warp as wp

from thermoflex_warp.environment.heating import PlateHeating
from thermoflex_warp.environment.shadow import SelfShadow
from thermoflex_warp.fe.mesh import PlateMesh, plate_axes
from thermoflex_warp.kernels import heating as kh
from thermoflex_warp.warp_setup import resolve_device

PLATE = NS(top_absorptivity=0.92, bottom_absorptivity=0.3, top_emissivity=0.85, bottom_emissivity=0.8,
           electrical_efficiency=0.0, cell_face="top")
ENV = NS(fluxes=("solar", "albedo", "earth_ir"), solar_flux=1361.0, albedo=0.3, earth_ir=237.0)
SUNS = {"hub shades 45 %": (-0.8138, -0.3420, -0.4698), "nothing hidden": (0.3, 0.1, -0.95)}


def best(fn, device, repeat):
    fn()
    wp.synchronize_device(device)
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        wp.synchronize_device(device)
        times.append(time.perf_counter() - t0)
    return min(times)


def run(size, device, repeat):
    nx, ny = size
    m = PlateMesh(2.0, 1.0, nx, ny, 2, np.array([0.6, 0.0, 0.0]), plate_axes((1, 0, 0), (0, 0, -1)))
    h = PlateHeating(m, PLATE, ENV, device)
    x = m.nodes[:, 0]
    k = 0.01
    slopes = wp.array(np.column_stack([0.5 * k * x ** 2, k * x, 0 * x, 0 * x]), dtype=wp.float64, device=device)
    t0 = time.perf_counter()
    sh = SelfShadow([m], (1.2, 1.2, 1.2), device)
    wp.synchronize_device(device)
    row = {"mesh": f"{nx}x{ny}", "elements": m.n_elements, "points": sh.n_points, "triangles": sh.n_triangles,
           "build_s": time.perf_counter() - t0,
           "refit_s": best(lambda: sh.refit([slopes]), device, repeat)}
    for name, sun in SUNS.items():
        s = np.asarray(sun) / np.linalg.norm(sun)
        prm = kh.make_params(R=m.C_BP, sun=s, nadir=(0.0, 0.0, 1.0), f_sun=1.0, albedo_factor=0.3, H=1.078,
                             solar_flux=1361.0, albedo_flux=408.0, ir_flux=237.0, alpha_top=0.92, alpha_bottom=0.3,
                             eps_top=0.85, eps_bottom=0.8, eta_top=0.0, eta_bottom=0.0, deformed=1)
        row[f"rays_s ({name})"] = best(lambda: sh.shade_elements(0, h, prm, slopes, flux=h.flux, earth_samples=0), device, repeat)
        row[f"lit ({name})"] = sh.illuminated_fraction(0, h, prm, slopes)
        row[f"earth_rays_s ({name})"] = best(
            lambda: sh.shade_elements(0, h, prm, slopes, flux=h.flux, solar=False), device, max(1, repeat // 2))
        row[f"heating_s ({name})"] = best(lambda: h.element_fluxes(prm, slopes), device, repeat)
    return row


def earth_error(device="cpu", counts=(16, 32, 64, 128, 256), reference=16384, attitudes=12, seed=1):
    """The error table of docs/shading.md: |share(N) - share(reference)| x F(gamma)/F(0) over the
    aluminium-plate geometry (16 x 8, flat), both faces, albedo (exact model) and IR, under nadir and
    ``attitudes - 1`` random tilts (0.5 rad rms), 500 km."""
    from thermoflex_warp.kernels.heating import view_factor
    from thermoflex_warp.rotations import rotvec_to_matrix
    m = PlateMesh(2.0, 1.0, 16, 8, 2, np.array([0.6, 0.0, 0.0]), plate_axes((1, 0, 0), (0, 0, -1)))
    h = PlateHeating(m, PLATE, ENV, device)
    rng = np.random.default_rng(seed)
    As = [np.eye(3)] + [rotvec_to_matrix(rng.normal(size=3) * 0.5) for _ in range(attitudes - 1)]
    H = 1.0785
    sun = np.array([0.5, 0.3, -0.8]) / np.linalg.norm([0.5, 0.3, -0.8])
    weights, shares = [], {}
    for A in As:
        nz = (m.C_BP @ np.array([0, 0, 1.0])) @ (A.T @ np.array([0, 0, 1.0]))
        F = view_factor(np.array([nz, -nz]), H) * H ** 2
        weights.append(np.array([F[0], F[1], F[0], F[1]])[:, None, None])
    for n in tuple(counts) + (reference,):
        sh = SelfShadow([m], (1.2, 1.2, 1.2), device, earth_samples=n)
        sh.refit()
        vals = []
        for A in As:
            prm = kh.make_params(R=m.C_BP, sun=sun, nadir=A.T @ np.array([0, 0, 1.0]), f_sun=1.0, albedo_factor=0.8,
                                 H=H, solar_flux=1361.0, albedo_flux=408.0, ir_flux=237.0, alpha_top=0.92,
                                 alpha_bottom=0.3, eps_top=0.85, eps_bottom=0.8, eta_top=0.0, eta_bottom=0.0,
                                 albedo_exact=1)
            vals.append(sh.shade_elements(0, h, prm, solar=False, earth_samples=n)[1].numpy().copy())
        shares[n] = np.array(vals)
    W = np.array(weights)
    ref = shares[reference]
    rows = []
    for n in counts:
        e = np.abs(shares[n] - ref) * W
        rows.append({"samples": n, "max": float(e.max()), "rms": float(np.sqrt(np.mean(e ** 2))),
                     "p99": float(np.quantile(e, 0.99))})
    hidden = (1.0 - ref) * W
    return {"reference": reference, "points": int(ref[0, 0].size), "attitudes": attitudes,
            "hidden_max": float(hidden.max()), "hidden_mean": float(hidden.mean()), "rows": rows}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--sizes", default="160x80,224x112,320x160")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--earth-error", action="store_true", help="the Earth-view estimate's error table instead")
    a = ap.parse_args(argv)
    device = resolve_device(a.device)
    if a.earth_error:
        print(json.dumps(earth_error(device), indent=2))
        return
    rows = [run(tuple(int(v) for v in s.split("x")), device, a.repeat) for s in a.sizes.split(",")]
    if a.json:
        print(json.dumps({"device": str(wp.get_device(device)), "rows": rows}, indent=2))
    else:
        print(f"device: {wp.get_device(device)} ({wp.get_device(device).name})")
        for r in rows:
            print(", ".join(f"{k} = {v:.4g}" if isinstance(v, float) else f"{k} = {v}" for k, v in r.items()))


if __name__ == "__main__":
    main()
