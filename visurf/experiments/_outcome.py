"""What a variant produced, as metrics see it: :class:`Outcome` and its :class:`ContactTrace`.

A metric (built in, or a plugin of entry-point group ``visurf.metrics``) is
a callable ``metric(outcome) -> float``: NaN where it does not apply (a
dimple radius with no dimple). It runs on the worker, right after the
variant, and must not write files or keep state between calls.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from visurf.forms import BSplineCurve, BSplineSurface
from visurf.typing import FloatArray

#: Parameter samples per direction of the grid the geometric metrics use.
SAMPLES_PER_DIRECTION = 49


@dataclass(frozen=True, slots=True)
class ContactTrace:
    """The contact between tool and form, sample by sample (haptic cycles, or locus samples).

    Attributes:
        dt_s: the time each sample stands for, s, shape (n,).
        penetration_m: the tool's penetration, m (0 out of contact), shape (n,).
        force_n: magnitude of the contact force fed back to the hand, N, shape (n,).
        in_contact: whether the tool touched a form, shape (n,).
    """

    dt_s: FloatArray
    penetration_m: FloatArray
    force_n: FloatArray
    in_contact: np.ndarray[Any, np.dtype[np.bool_]]

    @staticmethod
    def empty() -> ContactTrace:
        """A trace of no samples."""
        z = np.zeros(0)
        return ContactTrace(z, z, z, np.zeros(0, dtype=bool))

    @staticmethod
    def of(rows: list[tuple[float, float, float, bool]]) -> ContactTrace:
        """A trace from ``(dt_s, penetration_m, force_n, in_contact)`` rows."""
        if not rows:
            return ContactTrace.empty()
        dt, pen, force, touch = zip(*rows, strict=True)
        return ContactTrace(
            np.asarray(dt, dtype=float),
            np.asarray(pen, dtype=float),
            np.asarray(force, dtype=float),
            np.asarray(touch, dtype=bool),
        )


@dataclass(frozen=True, slots=True)
class Samples:
    """The forms sampled on one parameter grid (surfaces), for the geometric metrics.

    Attributes:
        points: the variant's form, shape (n_u, n_v, 3), m.
        initial: the initial form at the same parameters, shape (n_u, n_v, 3), m.
        normals: the initial form's unit normals there, shape (n_u, n_v, 3).
    """

    points: FloatArray
    initial: FloatArray
    normals: FloatArray

    @property
    def displacement_m(self) -> FloatArray:
        """How far each sample moved along the initial normal, m, (n_u, n_v): < 0 pressed in."""
        return np.asarray(np.sum((self.points - self.initial) * self.normals, axis=-1))

    @property
    def moved_m(self) -> FloatArray:
        """How far each sample moved, m, (n_u, n_v)."""
        return np.asarray(np.linalg.norm(self.points - self.initial, axis=-1))


class Outcome:
    """A finished variant: its final form, where it started, and what the tool felt.

    Args:
        form: the final form.
        initial_form: the form before the first deformation.
        base_form: the unedited base's final form (None for the base itself).
        params: the variant's parameters, path -> value.
        seed: the variant's seed.
        contacts: the contact trace.
        applied: deformations applied.
        refused: deformations the form refused (it kept its shape).
        sim_time_s: simulated time the variant covered, s (0 for a process replay).
    """

    def __init__(
        self,
        form: BSplineCurve | BSplineSurface,
        initial_form: BSplineCurve | BSplineSurface,
        base_form: BSplineCurve | BSplineSurface | None,
        *,
        params: Mapping[str, Any],
        seed: int,
        contacts: ContactTrace,
        applied: int,
        refused: int,
        sim_time_s: float = 0.0,
    ) -> None:
        self.form = form
        self.initial_form = initial_form
        self.base_form = base_form
        self.params = dict(params)
        self.seed = seed
        self.contacts = contacts
        self.applied = applied
        self.refused = refused
        self.sim_time_s = sim_time_s

    @functools.cached_property
    def samples(self) -> Samples | None:
        """The forms on a grid over the initial form's domain; None for curves."""
        form, initial = self.form, self.initial_form
        if not isinstance(form, BSplineSurface) or not isinstance(initial, BSplineSurface):
            return None
        (u0, u1), (v0, v1) = initial.domain
        us = np.linspace(u0, u1, SAMPLES_PER_DIRECTION)
        vs = np.linspace(v0, v1, SAMPLES_PER_DIRECTION)
        uu, vv = np.meshgrid(us, vs, indexing="ij")
        normals = np.asarray(initial.normal(uu.ravel(), vv.ravel())).reshape((*uu.shape, 3))
        return Samples(
            np.asarray(form.evaluate_grid(us, vs)),
            np.asarray(initial.evaluate_grid(us, vs)),
            normals,
        )
