"""Warp kernels of thermoflex-warp (installed as ``thermoflex_warp.kernels``).

Every kernel is float64, one element (or one point, or one sparse entry) per thread, and
device-agnostic: the same code runs on ``"cpu"`` and ``"cuda:N"``.  Each module keeps a
thin Python launcher beside its kernels.

- :mod:`.shape`     bilinear and Bogner-Fox-Schmit (Hermite) shape functions, Gauss rules
- :mod:`.heating`   deformed normals and absorbed solar / albedo / Earth-IR fluxes
- :mod:`.shadow`    self-shadowing: rays toward the sun and the Earth against the hub + panel mesh
- :mod:`.thermal`   T0/T1 element capacity, conduction, radiation residual and tangent
- :mod:`.assembly`  deterministic gather assembly of element blocks into CSR values
"""

import warp as _wp

_wp.config.quiet = True
_wp.config.log_level = 30  # no init banner; warnings still shown
