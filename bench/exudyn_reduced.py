"""The reduced structural step side by side with Exudyn's FFRF reduced-order model (issue 18 item 5).

One process times, on the same satellite (a 50 kg hub, one 2 m x 1 m x 10 mm aluminium plate
clamped to it, [structure] modes = 20, dt = 1 ms, free attitude, mechanical only):

- this project's dense reduced step (solvers/reduced_fast.py) and the StructuralStepper it
  replaces, each as the stepper alone (``stepper.step`` in a loop) and as a whole run
  (``Simulation.run``, recording every ``--every`` steps);
- Exudyn's ``ObjectFFRFreducedOrder`` (C++ FFRF terms, generalised-alpha: ``exu.SolveDynamic`` with
  ``DynamicSolverType.GeneralizedAlpha``, the same spectral radius, modified Newton, dense linear
  solver, no solution file), built from this project's own reduced data.

Exudyn's FFRF object wants nodal *positions* (3 coordinates a node) and a mass matrix over them;
the plate element's dofs are w, its slopes and u, v, which are not positions.  The plate is
therefore exported as its 4 x 4 Gauss points of every element (the quadrature of the element's
own mass matrix), each a point mass rho h dA with the mode basis Psi = N(x_g) Phi of this
project's clamped modes: every mass integral Exudyn forms from them (mass, centre of mass,
inertia, Psi^T M Psi, the rotation-coupling matrices mPsiTildePsi, ...) is then the same Gauss sum
that gives this project's invariants, exactly.  The reduced stiffness is this project's
Phi^T K Phi = diag(omega^2) and the damping the same Rayleigh factors; the hub is an
ObjectRigidBody on the FFRF object's reference node.  The check that it is the same satellite:
the free-floating satellite's first bending frequency, Exudyn's ComputeODE2Eigenvalues against
this project's analysis.modes.free_floating_frequencies (and the invariants printed beside
each other).  Exudyn has no geometric stiffening: the side-by-side case runs without it (the
fast path's figures with it are printed too).

Exudyn is not a dependency of the project: install it in a separate environment,

    python -m venv /tmp/exuvenv --system-site-packages && /tmp/exuvenv/bin/pip install exudyn==1.13.6
    PYTHONPATH=. /tmp/exuvenv/bin/python bench/exudyn_reduced.py [--steps 2000] [--repeat 3] [--json out.json]

Without Exudyn the script still times the two steppers of this project.
"""
import argparse
import json
import time
import warnings

import numpy as np
import scipy.sparse as sp

from thermoflex_warp.config.case import load_case
from thermoflex_warp.fe.plate import hermite_np


def satellite_case(mesh=(16, 8), modes=20, dt=1e-3, stiffening=False, tip=0.01, every=1000):
    """The benchmark satellite: the aluminium-plate case with a 50 kg hub (inertia 5 kg m^2 about
    every axis), a 10 mm plate, free attitude spinning at (0, 0.02, 0.01) rad/s from the inertial
    attitude, the first clamped mode started at ``tip`` metres of tip deflection."""
    return load_case("aluminium-plate").override({
        "hub.mass": 50.0, "hub.inertia": [[5.0, 0.0, 0.0], [0.0, 5.0, 0.0], [0.0, 0.0, 5.0]],
        "plate.0.thickness": 0.01, "plate.0.mesh": list(mesh), "structure.modes": modes,
        "structure.geometric_stiffening": stiffening, "structure.initial_modal_amplitude": [[tip]],
        "solver.dt": dt, "attitude.mode": "free", "attitude.initial": [0.0, 0.0, 0.0, 1.0],
        "attitude.angular_velocity": [0.0, 0.02, 0.01], "output.every": every})


# ---------------------------------------------------------------- the export to Exudyn
def gauss_points(structure, plate=0, order=4):
    """(positions (n, 3) [m, hub axes], masses (n,) [kg], Psi (3n, N): displacement (x, y, z, hub axes)
    at each point per modal coordinate) of the plate's order x order Gauss points in every element."""
    body, mesh = structure.bodies[plate], structure.meshes[plate]
    fe = body.fe
    x, wq = np.polynomial.legendre.leggauss(order)
    x, wq = 0.5 * (x + 1.0), 0.5 * wq
    corners = [(0, 0), (1, 0), (1, 1), (0, 1)]
    pts, masses, rows = [], [], []
    origin, conn = mesh.element_origin, mesh.connectivity
    m_area = fe.mass / mesh.area                       # rho h [kg/m^2] (one section over the plate)
    for e in range(mesh.n_elements):
        for j, t in enumerate(x):
            for i, s in enumerate(x):
                N = np.zeros((3, fe.n))                 # (u, v, w) in plate axes from the full nodal dofs
                bil = mesh.bilinear_weights(s, t)
                for k, node in enumerate(conn[e]):
                    ix, iy = corners[k]
                    for d in range(4):
                        N[2, 6 * node + d] = hermite_np(s, mesh.a, ix, d % 2) * hermite_np(t, mesh.b, iy, d // 2)
                    N[0, 6 * node + 4] = bil[k]
                    N[1, 6 * node + 5] = bil[k]
                rows.append(N[:, fe.free])
                pts.append([origin[e, 0] + s * mesh.a, origin[e, 1] + t * mesh.b, 0.0])
                masses.append(m_area * mesh.a * mesh.b * wq[i] * wq[j])
    C = body.C
    P = body.root + np.array(pts) @ C.T
    Psi = np.vstack([C @ (Nf @ body.Phi) for Nf in rows])          # (3n, N), hub axes
    return P, np.array(masses), Psi


def exudyn_satellite(structure, state0, node_type="RotationEulerParameters"):
    """(exu, SystemContainer, mbs, cms) of the satellite in Exudyn, at this project's initial state."""
    import exudyn as exu
    import exudyn.itemInterface as eii
    from exudyn.FEM import FEMinterface, ObjectFFRFreducedOrderInterface
    case = structure.case
    P, m, Psi = gauss_points(structure)
    fem = FEMinterface()
    fem.nodes = {"Position": P}
    fem.massMatrix = sp.diags(np.repeat(m, 3)).tocsr()
    fem.stiffnessMatrix = sp.csr_matrix((3 * len(m), 3 * len(m)))
    fem.modeBasis = {"matrix": Psi, "type": "NormalModes"}
    cms = ObjectFFRFreducedOrderInterface(fem, rigidBodyNodeType="NodeType." + node_type)
    cms.stiffnessMatrixReduced = structure.K_ff.toarray()           # Phi^T K Phi = diag(omega^2), this project's
    SC = exu.SystemContainer()
    mbs = SC.AddSystem()
    A0, w0 = state0.A, state0.w
    d = case.damping
    cms.AddObjectFFRFreducedOrder(mbs, positionRef=list(state0.R), initialVelocity=list(state0.Rd),
                                  rotationMatrixRef=A0, initialAngularVelocity=list(A0 @ w0),
                                  massProportionalDamping=float(d.rayleigh_mass),
                                  stiffnessProportionalDamping=float(d.rayleigh_stiffness))
    Ih = np.asarray(case.hub.inertia, dtype=float)
    mbs.AddObject(eii.ObjectRigidBody(physicsMass=float(case.hub.mass), nodeNumber=cms.nRigidBody,
                                      physicsInertia=[Ih[0, 0], Ih[1, 1], Ih[2, 2], Ih[1, 2], Ih[0, 2], Ih[0, 1]]))
    mbs.SetNodeParameter(cms.nGenericODE2, "initialCoordinates", list(state0.q))
    mbs.SetNodeParameter(cms.nGenericODE2, "initialCoordinates_t", list(state0.qd))
    mbs.Assemble()
    return exu, SC, mbs, cms


def exudyn_settings(exu, dt, steps, rho_inf, tol):
    s = exu.SimulationSettings()
    ti = s.timeIntegration
    ti.numberOfSteps = steps
    ti.endTime = dt * steps
    ti.generalizedAlpha.spectralRadius = rho_inf
    ti.generalizedAlpha.computeInitialAccelerations = True
    ti.newton.useModifiedNewton = True
    ti.newton.relativeTolerance = tol
    ti.verboseMode = 0
    s.solutionSettings.writeSolutionToFile = False
    s.solutionSettings.sensorsWritePeriod = 1e9
    s.displayComputationTime = False
    s.displayStatistics = False
    s.linearSolverType = exu.LinearSolverType.EXUdense
    return s


def exudyn_first_frequency(structure, state0):
    """Exudyn's lowest elastic frequency [Hz] of the satellite at rest (Rxyz node: no constraint)."""
    import copy
    s0 = copy.copy(state0)
    s0.w, s0.Rd, s0.q, s0.qd, s0.R = np.zeros(3), np.zeros(3), np.zeros_like(state0.q), np.zeros_like(state0.q), \
        np.zeros(3)
    s0.A = np.eye(3)
    exu, SC, mbs, _ = exudyn_satellite(structure, s0, node_type="RotationRxyz")
    from exudyn.solver import ComputeODE2Eigenvalues
    f, _ = ComputeODE2Eigenvalues(mbs, convert2Frequencies=True)
    f = np.sort(np.asarray(f))
    return float(f[f > 1e-6 * f.max()][0])


# ---------------------------------------------------------------- timing
def time_stepper(model, steps, tier):
    """steps/s of the stepper alone (stepper.step in a loop, after 10 warm-up steps) of ``model``, the
    Newton iterations a step, the final state and whether the dense path ran.  One model for all the
    steppers compared: the modes' signs (and so q) are those of one eigensolve."""
    import os
    from thermoflex_warp.solvers.mechanical import mech_state, structural_stepper
    os.environ["THERMOFLEX_REDUCED_STEP"] = tier          # "kernel" (the default), "dense" or "reference"
    try:
        stp = structural_stepper(model)
    finally:
        os.environ.pop("THERMOFLEX_REDUCED_STEP")
    s = mech_state(model.initial_state())
    h = model.dt
    for k in range(10):
        s, _ = stp.step(s, h, k)
    its = 0
    t0 = time.perf_counter()
    for k in range(steps):
        s, it = stp.step(s, h, k)
        its += it
    assert stp.tier == tier, (stp.tier, tier)
    return steps / (time.perf_counter() - t0), its / steps, s, stp.tier


def time_run(case, steps, tier):
    """steps/s of a whole mechanical-only run (Simulation.run: time grid, runaway check, recorder)."""
    import os
    from thermoflex_warp.simulation import Simulation
    os.environ["THERMOFLEX_REDUCED_STEP"] = tier
    try:
        sim = Simulation(case, mechanical_only=True)
    finally:
        os.environ.pop("THERMOFLEX_REDUCED_STEP")
    sim.state
    t0 = time.perf_counter()
    sim.run(t_end=steps * sim.dt, progress=False)
    return steps / (time.perf_counter() - t0)


def time_exudyn(structure, state0, steps, rho_inf, tol, node_type):
    """(steps/s, modal coordinates at the end, Newton iterations a step, Jacobians) of Exudyn's
    generalised-alpha solve (MainSolverImplicitSecondOrder: what exu.SolveDynamic runs for
    DynamicSolverType.GeneralizedAlpha), from the assembled system to the end."""
    exu, SC, mbs, cms = exudyn_satellite(structure, state0, node_type)
    st = exudyn_settings(exu, structure.case.solver.dt, steps, rho_inf, tol)
    solver = exu.MainSolverImplicitSecondOrder()
    t0 = time.perf_counter()
    solver.SolveSystem(mbs, st)
    rate = steps / (time.perf_counter() - t0)
    q = np.asarray(mbs.GetNodeOutput(cms.nGenericODE2, exu.OutputVariableType.Coordinates))
    return rate, q, solver.it.newtonStepsCount / steps, solver.it.newtonJacobiCount


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--mesh", default="16x8")
    ap.add_argument("--modes", type=int, default=20)
    ap.add_argument("--json", default=None)
    args = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    mesh = tuple(int(v) for v in args.mesh.split("x"))
    case = satellite_case(mesh, args.modes)
    from thermoflex_warp.analysis.modes import free_floating_frequencies
    from thermoflex_warp.model import build_model
    model = build_model(case, kind="mechanical-only")
    st = model.structure
    state0 = model.initial_state()
    out = {"mesh": args.mesh, "modes": args.modes, "dt_s": model.dt, "steps": args.steps}
    out["f1_hz"] = float(free_floating_frequencies(st, 1)[0])
    try:
        import exudyn
        out["exudyn_version"] = exudyn.__version__
    except ImportError:
        exudyn = None
    if exudyn is not None:
        out["f1_exudyn_hz"] = exudyn_first_frequency(st, state0)
        out["f1_rel_diff"] = out["f1_exudyn_hz"] / out["f1_hz"] - 1.0
    rows = {}
    stiff = build_model(satellite_case(mesh, args.modes, stiffening=True), kind="mechanical-only")
    for rep in range(args.repeat):            # alternating, so that a busy machine hits every row alike
        for name, fn in (("kernel_stepper", lambda: time_stepper(model, args.steps, "kernel")[0]),
                         ("dense_stepper", lambda: time_stepper(model, args.steps, "dense")[0]),
                         ("reference_stepper", lambda: time_stepper(model, args.steps, "reference")[0]),
                         ("kernel_run", lambda: time_run(case, args.steps, "kernel")),
                         ("reference_run", lambda: time_run(case, args.steps, "reference")),
                         ("kernel_stepper_stiffened", lambda: time_stepper(stiff, args.steps, "kernel")[0]),
                         ("reference_stepper_stiffened", lambda: time_stepper(stiff, args.steps, "reference")[0])):
            rows.setdefault(name, []).append(fn())
        if exudyn is not None:
            for nt in ("RotationEulerParameters", "RotationRotationVector"):
                rate, _, its, jac = time_exudyn(st, state0, args.steps, case.solver.rho_inf,
                                                float(case.solver.tolerance), nt)
                rows.setdefault(f"exudyn_{nt}", []).append(rate)
                out[f"exudyn_{nt}_iterations_per_step"], out[f"exudyn_{nt}_jacobians"] = its, jac
    # the same answer: q after the steps, the dense steps and Exudyn against StructuralStepper (one model)
    _, it_fast, s_fast, _ = time_stepper(model, args.steps, "kernel")
    _, it_dense, s_dense, _ = time_stepper(model, args.steps, "dense")
    _, it_ref, s_ref, _ = time_stepper(model, args.steps, "reference")
    out["iterations_per_step"] = {"kernel": it_fast, "dense": it_dense, "reference": it_ref}
    qs = float(np.abs(s_ref.q).max())
    out["q_kernel_vs_reference"] = float(np.abs(s_fast.q - s_ref.q).max() / qs)
    out["q_dense_vs_reference"] = float(np.abs(s_dense.q - s_ref.q).max() / qs)
    out["steps_per_s"] = {k: float(np.median(v)) for k, v in rows.items()}
    out["steps_per_s_all"] = rows
    if exudyn is not None:
        _, q_exu, _, _ = time_exudyn(st, state0, args.steps + 10, case.solver.rho_inf, float(case.solver.tolerance),
                                     "RotationRotationVector")
        out["q_exudyn_vs_reference"] = float(np.abs(q_exu - s_ref.q).max() / qs)
    sps = out["steps_per_s"]
    print(f"satellite: mesh {args.mesh}, {args.modes} modes, dt {model.dt} s, {args.steps} steps, "
          f"median of {args.repeat}")
    for k, v in sps.items():
        print(f"  {k:32s} {v:9.0f} steps/s")
    print(f"  kernel / reference: stepper {sps['kernel_stepper'] / sps['reference_stepper']:.2f}x, "
          f"run {sps['kernel_run'] / sps['reference_run']:.2f}x, stiffened stepper "
          f"{sps['kernel_stepper_stiffened'] / sps['reference_stepper_stiffened']:.2f}x; dense (NumPy) / reference: "
          f"{sps['dense_stepper'] / sps['reference_stepper']:.2f}x")
    its = out["iterations_per_step"]
    print(f"  Newton iterations a step: kernel {its['kernel']:.3f}, dense {its['dense']:.3f}, "
          f"reference {its['reference']:.3f}")
    if exudyn is not None:
        exu_best = max(v for k, v in sps.items() if k.startswith("exudyn_"))
        out["exudyn_best"] = exu_best
        print(f"  kernel / Exudyn (its faster node type): stepper {sps['kernel_stepper'] / exu_best:.2f}x, "
              f"run {sps['kernel_run'] / exu_best:.2f}x")
        for nt in ("RotationEulerParameters", "RotationRotationVector"):
            print(f"  Exudyn {nt}: {out[f'exudyn_{nt}_iterations_per_step']:.3f} Newton iterations a step, "
                  f"{out[f'exudyn_{nt}_jacobians']} Jacobians")
        print(f"  first elastic frequency: {out['f1_hz']:.6f} Hz here, {out['f1_exudyn_hz']:.6f} Hz Exudyn "
              f"({100 * out['f1_rel_diff']:+.2e} %)")
        print(f"  q after {args.steps + 10} steps against StructuralStepper: Exudyn {out['q_exudyn_vs_reference']:.2e}, "
              f"kernel {out['q_kernel_vs_reference']:.2e}, dense {out['q_dense_vs_reference']:.2e} (max-norm relative)")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)
    return out


if __name__ == "__main__":
    main()
