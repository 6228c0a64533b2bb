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

With self-shadowing, :func:`write_shadow_points` also writes ``shadow_points.xdmf`` (+ HDF5): the
quadrature points of every plate as vertices at their deformed position in hub axes [m]
(bilinear in the element's corners), point data ``sunlit_top``, ``sunlit_bottom`` (1 lit, 0
shadowed or facing away) and ``displacement`` [m, hub axes]: the points the rays start from.
"""
import numpy as np

from ..constants import FACE_FLUX_NAMES


def _in_folder_of(path, write):
    """Run write(file name) with the working directory at path's folder (meshio writes the .h5
    beside the working directory, not beside the .xdmf)."""
    import os
    from pathlib import Path
    path = Path(path).resolve()
    here = os.getcwd()
    os.chdir(path.parent)
    try:
        write(path.name)
    finally:
        os.chdir(here)
    return path


def write_shadow_points(results, path):
    """Write the sunlit indicator of every quadrature point as an XDMF time series of vertices;
    returns the path, or None without meshio or without the arrays."""
    try:
        import meshio
    except ImportError:
        return None
    a = results.arrays
    plates = sorted(int(k[len("quadrature_sunlit_plate"):]) for k in a if k.startswith("quadrature_sunlit_plate"))
    if not plates or any(f"mesh_cells_plate{i}" not in a or f"mesh_quadrature_plate{i}" not in a for i in plates):
        return None
    weights, points0 = {}, []
    for i in plates:
        s, t = a[f"mesh_quadrature_plate{i}"].T
        W = np.stack([(1 - s) * (1 - t), s * (1 - t), s * t, (1 - s) * t], axis=1)        # (point, corner)
        weights[i] = W
        X = a[f"mesh_nodes_plate{i}"][a[f"mesh_cells_plate{i}"]]                         # (element, corner, 3)
        points0.append(np.einsum("qk,ekd->eqd", W, X).reshape(-1, 3))
    points0 = np.vstack(points0)
    vertices = np.arange(points0.shape[0]).reshape(-1, 1)

    def write(name):
        with meshio.xdmf.TimeSeriesWriter(name) as w:
            w.write_points_cells(points0, [("vertex", vertices)])
            for k, t in enumerate(a["time"]):
                lit = np.vstack([a[f"quadrature_sunlit_plate{i}"][k].reshape(-1, 2) for i in plates])
                disp = []
                for i in plates:
                    cells = a[f"mesh_cells_plate{i}"]
                    key = f"nodal_displacement_plate{i}"
                    if key in a:
                        d = a[key][k] @ a[f"mesh_axes_plate{i}"].T                         # plate -> hub axes
                        disp.append(np.einsum("qk,ekd->eqd", weights[i], d[cells]).reshape(-1, 3))
                    else:
                        disp.append(np.zeros((cells.shape[0] * weights[i].shape[0], 3)))
                w.write_data(float(t), point_data={"sunlit_top": lit[:, 0], "sunlit_bottom": lit[:, 1],
                                                   "displacement": np.vstack(disp)})
    return _in_folder_of(path, write)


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
    return _in_folder_of(path, lambda name: _write_series(meshio, name, a, plates, points0, quads))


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
