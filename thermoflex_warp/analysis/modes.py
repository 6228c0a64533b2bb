"""Modal analysis: each plate clamped at its root, and the free-floating satellite."""
import numpy as np
import scipy.sparse as sp

from ..fe import linalg
from ..structure.system import Structure
from ..warp_setup import resolve_device


def free_floating_frequencies(structure: Structure, count=6):
    """Elastic natural frequencies [Hz] of the unconstrained satellite at rest (rigid zeros left out)."""
    M = structure.mass_matrix(np.eye(3), np.zeros(structure.nf))
    K = sp.block_diag([sp.csr_matrix((6, 6)), structure.K_ff], format="csr")
    k = min(count + 6, K.shape[0] - 2)
    lam = linalg.lowest_eigenpairs(K, M, k, shift=-1.0, vectors=False, dense=K.shape[0] <= 600)
    scale = max(abs(lam).max(), 1e-300)
    elastic = lam[lam > 1e-9 * scale]
    return (np.sqrt(elastic) / (2 * np.pi))[:count]


#: the largest ``count`` of :func:`modes`
MAX_COUNT = 1000


def check_count(count):
    """``count`` as an int in 1..MAX_COUNT, else CaseError (a ValueError) naming ``count``."""
    from ..errors import CaseError
    allowed = f"an integer in 1..{MAX_COUNT}"
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)):
        raise CaseError("count", count, "expected an integer", allowed)
    if not 1 <= int(count) <= MAX_COUNT:
        raise CaseError("count", count, "out of range", allowed)
    return int(count)


def modes(case, count=6, device=None):
    """{'plate_clamped_hz': [[...] per plate], 'free_floating_hz': [...]} natural frequencies [Hz]
    (``count`` per list, 1..1000; fewer where the mesh has fewer)."""
    from ..config.budget import check_budget, estimate
    from ..config.case import load_case
    count = check_count(count)
    case = load_case(case)
    check_budget(estimate(case, "mechanical-only"))   # the structure's memory, before it is built
    device = resolve_device(device or "cpu")
    st = Structure(case, device)
    clamped = [b.fe.clamped_modes(count)[0].tolist() for b in st.bodies]
    return {"plate_clamped_hz": clamped, "free_floating_hz": free_floating_frequencies(st, count).tolist()}


def spinning_frequencies(structure: Structure, omega_hub, count=4):
    """Elastic frequencies [Hz] of the plates with the hub spinning at a constant rate omega_hub
    [rad/s, hub axes] about its origin (linearised about the undeflected, stretched state):

        M q'' + G(w) q' + (K + Kg(w) + K_cf(w)) q = 0,

    G the Coriolis (gyroscopic) matrix, K_cf = sum_ij W_ij S_ij the centrifugal softening and Kg the
    geometric stiffening of the steady centrifugal stretch (absent when structure.stiffening is off).
    Solved as a first-order eigenproblem; the lowest ``count`` frequencies.
    """
    from scipy.linalg import eig
    w = np.asarray(omega_hub, dtype=float)
    Keff = structure.K_ff + structure.centrifugal_stiffness(w)
    Kg = structure.geometric_stiffness(np.eye(3), np.zeros(3), w, np.zeros(3))
    if Kg is not None:
        Keff = Keff + Kg
    G = structure.coriolis_matrix(w)
    n = structure.nf
    M = structure.M_ff.toarray()
    Minv = np.linalg.inv(M)
    Asys = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ Keff.toarray(), -Minv @ G.toarray()]])
    lam = eig(Asys, right=False)
    f = np.sort(np.abs(lam.imag[lam.imag > 0])) / (2 * np.pi)
    unstable = lam.real.max() > 1e-9 * np.abs(lam).max()
    return f[:count], bool(unstable), lam
