"""An example user-defined ViSurf tool, written only against the public protocol.

``DimpleTool`` has a spherical probe of radius ``probe_radius_m``. When the
probe touches a form it stamps a dimple: the contact point is pushed
``depth_m`` into the form (away from the probe, along the contact normal),
over a region of radius ``size_m`` (metres) around it, by ViSurf's regional
push; the rest of the form is unchanged.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np

from visurf.errors import DeformationError
from visurf.tools import ContactInfo, DeformResult, Locus, ToolSpec, regional_push

__all__ = ["DimpleSpec", "DimpleTool"]


def _positive(value: Any, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not value > 0:
        raise ValueError(f"{name} must be a positive number, got {value!r}")
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return float(value)


class DimpleSpec(ToolSpec, frozen=True, tag="dimple"):
    """The dimple's parameters as a typed value (what deform requests and files carry)."""

    depth_m: float = 0.003
    size_m: float = 0.04
    probe_radius_m: float = 0.004


class DimpleTool:
    """Stamp a dimple of fixed depth (kind ``"dimple"``).

    Args:
        depth_m: depth of the dimple, metres.
        size_m: radius of the dimpled region, metres.
        probe_radius_m: radius of the probe sphere, metres.
    """

    kind: ClassVar[str] = "dimple"
    spec_type: ClassVar[type[DimpleSpec]] = DimpleSpec

    def __init__(
        self, depth_m: float = 0.003, size_m: float = 0.04, probe_radius_m: float = 0.004
    ) -> None:
        self.depth_m = _positive(depth_m, "depth_m")
        self.size_m = _positive(size_m, "size_m")
        self.probe_radius_m = _positive(probe_radius_m, "probe_radius_m")

    def spec(self) -> DimpleSpec:
        return DimpleSpec(
            depth_m=self.depth_m, size_m=self.size_m, probe_radius_m=self.probe_radius_m
        )

    def collide(self, form: Any, locus: Locus) -> ContactInfo:
        centre = np.asarray(locus.position_m, dtype=float)[: form.dim]
        proj = form.closest_point(centre)
        point = np.asarray(proj.points, dtype=float)
        dist = float(proj.distances)
        away = centre - point
        normal = away / dist if dist > 0 else np.eye(form.dim)[-1]
        pad = [0.0] * (3 - form.dim)
        inside = dist < self.probe_radius_m
        return ContactInfo(
            in_contact=inside,
            penetration_m=self.probe_radius_m - dist if inside else 0.0,
            normal=tuple([*normal.tolist(), *pad]),  # type: ignore[arg-type]
            point_m=tuple([*point.tolist(), *pad]),  # type: ignore[arg-type]
            params=tuple(float(x) for x in np.ravel(proj.params)),
        )

    def deform(self, form: Any, locus: Locus) -> DeformResult:
        contact = self.collide(form, locus)
        if not contact.in_contact:
            return DeformResult(form=form, region=(), changed=False)
        normal = np.asarray(contact.normal)[: form.dim]
        target = np.asarray(contact.point_m)[: form.dim] - self.depth_m * normal
        domains = form.domain if len(contact.params) == 2 else (form.domain,)
        region = []
        for axis, (s, (d0, d1)) in enumerate(zip(contact.params, domains, strict=True)):
            # metres -> parameter with a chord estimate of the form's speed
            step = 1e-3 * (d1 - d0)
            a, b = max(d0, s - step), min(d1, s + step)
            pa, pb = list(contact.params), list(contact.params)
            pa[axis], pb[axis] = a, b
            speed = float(np.linalg.norm(form(*pb) - form(*pa))) / (b - a)
            if not speed > 0:
                raise DeformationError("the form is degenerate at the contact")
            half = self.size_m / speed
            region.append((max(d0, s - half), min(d1, s + half)))
        new = regional_push(form, tuple(region), contact.params, target)
        return DeformResult(form=new, region=tuple(region), changed=True)
