"""Low-level B-spline numerics, for code that builds on forms (the tools).

The :mod:`visurf.forms` package exports the forms and what a user does with
them; this module exports the pieces a deformation is computed from: the
basis functions as matrices, knot multiplicities, parameter checks, and the
compiled (numba) kernels the haptic fast path calls in its own loops.

* :func:`basis_matrix`: the B-spline basis at many parameters as a matrix.
* :func:`multiplicity`: how often a value occurs in a knot vector.
* :func:`domain_params`: validate parameters against a form's domain.
* Compiled kernels: :func:`find_span`, :func:`ders_basis`,
  :func:`surface_ders1`, :func:`sample_basis`, and :func:`warm_up` to
  compile them ahead of use.
* Change tracking: :class:`Box` / :func:`changed_box` (the parameter box a
  refinement changed), :class:`FormDelta` / :func:`form_delta` /
  :func:`form_nbytes` (a form as the change from another, for a history),
  :func:`inherit_samples` (projection samples carried over to a deformed form).
* :func:`check_tolerance`: validate a knot-removal tolerance.
"""

from visurf.forms._basis import basis_matrix, domain_params, multiplicity
from visurf.forms._change import Box, changed_box
from visurf.forms._delta import FormDelta, form_delta, form_nbytes
from visurf.forms._kernels import ders_basis, find_span, surface_ders1, warm_up
from visurf.forms._net_kernels import sample_basis
from visurf.forms._projection import inherit_samples
from visurf.forms._removal import check_tolerance

__all__ = [
    "Box",
    "FormDelta",
    "basis_matrix",
    "changed_box",
    "check_tolerance",
    "ders_basis",
    "domain_params",
    "find_span",
    "form_delta",
    "form_nbytes",
    "inherit_samples",
    "multiplicity",
    "sample_basis",
    "surface_ders1",
    "warm_up",
]
