"""Nodal fields for ParaView (``[output] fields = true``).

Recorded with the other series (arrays ``nodal_*_plate{i}``, ``element_flux_plate{i}`` and the
static ``mesh_*_plate{i}`` in results.npz: rows of ``io.results.ARRAYS``) and written by :func:`write_xdmf` as an XDMF time series (``fields.xdmf`` + HDF5,
through meshio) of every plate as quadrilaterals at its deformed position in hub axes [m]:
point data T0 [K], T1 [K/m], T_top, T_bottom [K], displacement [m, hub axes] (ParaView's
"Warp By Vector" shows the deformed plates);
cell data the absorbed fluxes [W/m^2] (element means of the quadrature values) and, with
``[environment] self_shadowing``, ``sunlit_top`` / ``sunlit_bottom`` [-]: the share of each element's
face that the sun reaches past the hub and the panels (its quadrature points' rays; 0 = shadowed
or facing away; in steps of the quadrature weights, 1/4 for the 2 x 2 rule).
"""
import numpy as np

from ..constants import FACE_FLUX_NAMES


def write_xdmf(results, path):
    """Write the recorded fields as an XDMF time series; returns the path, or None without meshio."""
    try:
        import meshio
    except ImportError:
        return None
    a = results.arrays
    plates = sorted(int(k[len("mesh_nodes_plate"):]) for k in a if k.startswith("mesh_nodes_plate"))
    if not plates:
        return None
    pts, cells, offs = [], [], 0
    for i in plates:
        pts.append(a[f"mesh_nodes_plate{i}"])
        cells.append(a[f"mesh_cells_plate{i}"] + offs)
        offs += a[f"mesh_nodes_plate{i}"].shape[0]
    points0 = np.vstack(pts)
    quads = np.vstack(cells)
    import os
    from pathlib import Path
    path = Path(path).resolve()
    here = os.getcwd()
    os.chdir(path.parent)          # meshio writes the .h5 beside the working directory, not the .xdmf
    try:
        _write_series(meshio, path.name, a, plates, points0, quads)
    finally:
        os.chdir(here)
    return path


def _write_series(meshio, name, a, plates, points0, quads):
    with meshio.xdmf.TimeSeriesWriter(name) as w:
        w.write_points_cells(points0, [("quad", quads)])
        for k, t in enumerate(a["time"]):
            pdata, cdata = {}, {}
            disp = []
            for i in plates:
                n = a[f"mesh_nodes_plate{i}"].shape[0]
                d = a[f"nodal_displacement_plate{i}"][k] if f"nodal_displacement_plate{i}" in a else np.zeros((n, 3))
                disp.append(d @ a[f"mesh_axes_plate{i}"].T)          # plate axes -> hub axes
            pdata["displacement"] = np.vstack(disp)
            if f"nodal_T0_plate{plates[0]}" in a:
                T0 = np.concatenate([a[f"nodal_T0_plate{i}"][k] for i in plates])
                T1 = np.concatenate([a[f"nodal_T1_plate{i}"][k] for i in plates])
                hh = np.concatenate([np.full(a[f"mesh_nodes_plate{i}"].shape[0], 0.5 * float(a[f"mesh_thickness_plate{i}"]))
                                     for i in plates])
                pdata.update(T0=T0, T1=T1, T_top=T0 + hh * T1, T_bottom=T0 - hh * T1)
            if f"element_flux_plate{plates[0]}" in a:
                fl = np.vstack([a[f"element_flux_plate{i}"][k] for i in plates])
                cdata = {f"flux_{name}": [fl[:, j]] for j, name in enumerate(FACE_FLUX_NAMES)}
            if f"element_sunlit_plate{plates[0]}" in a:
                lit = np.vstack([a[f"element_sunlit_plate{i}"][k] for i in plates])
                cdata.update(sunlit_top=[lit[:, 0]], sunlit_bottom=[lit[:, 1]])
            w.write_data(float(t), point_data=pdata, cell_data=cdata)
