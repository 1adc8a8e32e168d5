"""Low-level B-spline numerics, for code that builds on forms (the tools).

The :mod:`visurf.forms` package exports the forms and what a user does with
them; this module exports the pieces a deformation is computed from: the
basis functions as matrices, knot multiplicities, parameter checks, and the
compiled (numba) kernels the haptic fast path calls in its own loops.

* :func:`basis_matrix`: the B-spline basis at many parameters as a matrix.
* :func:`multiplicity`: how often a value occurs in a knot vector.
* :func:`domain_params`: validate parameters against a form's domain.
* Compiled kernels: :func:`find_span`, :func:`ders_basis`,
  :func:`surface_ders1`, and :func:`warm_up` to compile them ahead of use.
"""

from visurf.forms._basis import basis_matrix, domain_params, multiplicity
from visurf.forms._kernels import ders_basis, find_span, surface_ders1, warm_up

__all__ = [
    "basis_matrix",
    "ders_basis",
    "domain_params",
    "find_span",
    "multiplicity",
    "surface_ders1",
    "warm_up",
]
