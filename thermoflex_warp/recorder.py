"""The recorder: one row of every result array at each record time, driven by the table of
result arrays (``io.results.ARRAYS``: unit, shape, meaning, the run kinds that have it, and
how a row is computed from a :class:`RecordPoint`)."""
from functools import cached_property

import numpy as np

from .io.results import ARRAYS
from .rotations import matrix_to_quat, rotation_angle_deg


class RecordPoint:
    """The model and the state at one record time, with the quantities that several arrays share
    computed once (the heating at the tip, the tip interpolation, the momenta)."""

    def __init__(self, model, state, iterations):
        self.model, self.state, self.iterations = model, state, iterations
        self.t = None if state is None else state.t

    # ------------------------------------------------------------------ model parts
    def mesh(self, i):
        return self.model.meshes[i]

    def plate(self, i):
        return self.model.case.plates[i]

    # ------------------------------------------------------------------ heating
    @cached_property
    def _heating(self):
        m, s = self.model, self.state
        return m.heating(s.t, s.A, s.q if m.kind == "coupled" else None)

    @property
    def environment(self):
        return self._heating[0]

    @cached_property
    def tip_fluxes(self):
        """(plate, 6) absorbed fluxes at each tip point [W/m^2]: solar, albedo, IR x (top, bottom)."""
        _, params, slopes = self._heating
        return np.array([h.point_fluxes(p, sl)[0] for h, p, sl in zip(self.model.heaters, params, slopes)])

    @property
    def cell_pointing_error_deg(self):
        """(wing,) angle [deg] between each wing's cell-face normal (its inboard panel's, undeformed, the
        computed attitude) and the sun direction: 0 sun-pointing cells, 90 edge-on, 180 the cells turned
        away (a [[plate]] is a one-panel wing)."""
        m, s = self.model, self.state
        sun = np.asarray(self.environment.sun, dtype=float)
        out = []
        for lay in m.layout:
            p0 = lay.plates[0]
            mesh, pl = m.meshes[p0], m.case.plates[p0]
            turn = m.plate_drives[p0].rotation(s.t) if p0 in m.plate_drives else np.eye(3)
            n = s.A @ turn @ mesh.C_BP[:, 2] * (1.0 if pl.cell_face == "top" else -1.0)
            out.append(np.degrees(np.arccos(np.clip(n @ sun / np.linalg.norm(sun), -1.0, 1.0))))
        return np.array(out)

    @cached_property
    def panel_illuminated_fraction(self):
        """(plate,) sunlit share of each plate's cell-face area [-] (self-shadowing on)."""
        m = self.model
        _, params, slopes = self._heating
        return np.array([m.shadow.illuminated_fraction(i, h, p, sl, m.case.plates[i].cell_face)
                         for i, (h, p, sl) in enumerate(zip(m.heaters, params, slopes))])

    @cached_property
    def _sunlit(self):
        return {}

    def quadrature_sunlit(self, i):
        """(element, point, 2) sunlit indicator of the (top, bottom) face at each quadrature point of plate i."""
        if i not in self._sunlit:
            _, params, slopes = self._heating
            lit = self.model.shadow.shade_elements(i, self.model.heaters[i], params[i], slopes[i], earth_samples=0)[0]
            self._sunlit[i] = np.transpose(lit.numpy(), (2, 1, 0)).copy()
        return self._sunlit[i]

    def element_sunlit(self, i):
        """(element, 2) sunlit share of each element's (top, bottom) face of plate i [-] (self-shadowing on)."""
        return np.einsum("eqf,q->ef", self.quadrature_sunlit(i), self.mesh(i).quadrature[1])

    def element_fluxes(self, i):
        _, params, slopes = self._heating
        h = self.model.heaters[i]
        return h.host_fluxes(h.element_fluxes(params[i], slopes[i])).mean(axis=1)

    # ------------------------------------------------------------------ temperatures
    @cached_property
    def _plate_T(self):
        return self.model.thermal.split(self.state.T)

    def plate_T(self, i):
        return self._plate_T[i]

    def plate_T0_T1(self, i):
        """Nodal (T0, T1) of plate i (the mean and least-squares gradient of a layered profile)."""
        return self.model.thermal.plates[i].mean_and_gradient(self._plate_T[i])

    def plate_T_layers(self, i):
        """Nodal interface temperatures (n_nodes, nf) of a layered plate i, None for the linear model."""
        p = self.model.thermal.plates[i]
        return None if p.stack.kind == "linear" else p.nodal(self._plate_T[i]).copy()

    @cached_property
    def _tip_T(self):
        """Per plate: the tip's mean temperature T0 [K] and face difference T_top - T_bottom [K]."""
        tips = [p.at_point(Tp, nodes, wts)
                for (nodes, wts), p, Tp in zip(self.model.tips, self.model.thermal.plates, self._plate_T)]
        return [t[0] for t in tips], [t[1] for t in tips]

    @property
    def tip_T0(self):
        return self._tip_T[0]

    @property
    def tip_dT(self):
        return self._tip_T[1]

    @cached_property
    def face_extremes(self):
        tmax, tmin = [], []
        for p, Tp in zip(self.model.thermal.plates, self._plate_T):
            top, bot = p.face_temperatures(Tp)
            tmax.append(max(top.max(), bot.max()))
            tmin.append(min(top.min(), bot.min()))
        return tmax, tmin

    # ------------------------------------------------------------------ structure and attitude
    @property
    def tip_deflections(self):
        return self.model.structure.tip_deflections(self.state.q)

    @cached_property
    def _plate_fields(self):
        return self.model.structure.plate_fields(self.state.q)

    def nodal_displacement(self, i):
        return self._plate_fields[i][:, [4, 5, 0]].copy()

    @property
    def root_loads(self):
        """(forces (wing, 3) [N], moments (wing, 3) [N m]) the hub applies to the wings at their roots,
        wing axes (Structure.root_loads)."""
        return self.joint_loads[:2]

    @cached_property
    def joint_loads(self):
        """:attr:`root_loads` and the hinge moments (hinge,) [N m] (Structure.joint_loads)."""
        m, s = self.model, self.state
        m.structure.set_time(s.t)
        ext = m.loads.on_plates(s.t, s.q) if m.loads is not None else None
        return m.structure.joint_loads(s.A, s.Rdd, s.w, s.wd, s.q, s.qd, s.qdd, ext)

    @property
    def drive_angle(self):
        """(wing,) drive angles [rad] (structure/drives.py; 0 for a [[plate]])."""
        if self.state.drive is not None:
            return np.array(self.state.drive[:, 0])
        return np.array([0.0 if d is None else d.kinematics(self.t)[0] for d in self.model.drives])

    @cached_property
    def _momenta(self):
        s = self.state
        self.model.structure.set_time(s.t)
        return self.model.structure.momenta(s.A, s.R, s.Rd, s.w, s.q, s.qd)

    @property
    def linear_momentum(self):
        return self._momenta[0]

    @property
    def angular_momentum(self):
        if self.model.structure is None:          # the rigid satellite of a thermal-only run
            return self.model.attitude.angular_momentum(self.state.A, self.state.w)
        return self._momenta[1]

    @property
    def quaternion(self):
        return matrix_to_quat(self.state.A)

    @property
    def angular_velocity(self):
        return np.array(self.state.w)

    @property
    def attitude_error_deg(self):
        A_nom, _ = self.model.attitude.nominal(self.state.t)
        return rotation_angle_deg(A_nom, self.state.A)


class Recorder:
    """Rows of the result arrays of a model's run kind, one per :meth:`record` call."""

    def __init__(self, model):
        self.model = model
        fields = bool(model.case.output.fields)
        n = len(model.meshes)
        self.rows = {}          # name -> Array, in table order
        self.static = {}
        for pattern, row in ARRAYS.items():
            if model.kind not in row.kinds or (row.option == "fields" and not fields):
                continue
            for i, name in enumerate(row.names(pattern, n)):
                if row.applies is not None and not row.applies(model, i):
                    continue
                (self.static if row.static else self.rows)[name] = (row, i if row.per_plate else None)
        self.series = {name: [] for name in self.rows}

    def __len__(self):
        return len(self.series["time"])

    def record(self, state, iterations):
        """Append one row of every series for ``state`` (``iterations``: Newton iterations of the
        step that ended there, 0 at the start)."""
        r = RecordPoint(self.model, state, iterations)
        for name, (row, i) in self.rows.items():
            self.series[name].append(row.value(r) if i is None else row.value(r, i))

    def arrays(self) -> dict:
        """The recorded series (time axis first) and the static arrays, as results.npz holds them."""
        out = {name: np.asarray(self.series[name], dtype=float).astype(row.dtype, copy=False)
               for name, (row, _) in self.rows.items()}
        r = RecordPoint(self.model, None, 0) if self.static else None
        for name, (row, i) in self.static.items():
            out[name] = np.asarray(row.value(r, i)).astype(row.dtype)
        return out

    def load(self, arrays, upto=None):
        """Take the series of a results.npz (``arrays``) back, keeping the records at times <= ``upto`` [s]."""
        time = np.asarray(arrays["time"], dtype=float)
        n = len(time) if upto is None else int(np.count_nonzero(time <= upto + 1e-9 * max(abs(upto), 1.0)))
        for name in self.rows:
            if name not in arrays:
                raise ValueError(f"results.npz has no {name!r} (a run of another kind or case?)")
            self.series[name] = list(np.asarray(arrays[name])[:n])
