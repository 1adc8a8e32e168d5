"""Assertions shared by the tool tests."""

from __future__ import annotations

import json
from typing import Any

import msgspec
import numpy as np

from visurf.forms import BSplineSurface
from visurf.tools import default_registry


def assert_spec_round_trips(tool: Any, kind: str) -> None:
    """``tool.spec()`` survives JSON, rebuilds an equal tool, and the registry makes it too."""
    typed = tool.spec()
    text = msgspec.json.encode(typed)
    assert msgspec.json.decode(text, type=type(typed)) == typed  # the typed spec, exactly
    spec = json.loads(text)  # and as plain data
    assert spec["kind"] == kind == typed.kind
    rebuilt = type(tool)(**{k: v for k, v in spec.items() if k != "kind"})
    assert rebuilt == tool and rebuilt.spec() == tool.spec()
    # the registry builds it from the spec by its lazy import path
    assert default_registry().make(spec) == tool


def changed_outside(
    old: BSplineSurface,
    new: BSplineSurface,
    region: tuple[tuple[float, float], ...],
    samples: int = 151,
) -> float:
    """Largest move (m) of a point outside ``region`` on a ``samples``^2 grid of the unit domain."""
    g = np.linspace(0.0, 1.0, samples)
    uu, vv = np.meshgrid(g, g, indexing="ij")
    (u0, u1), (v0, v1) = region
    out = (uu < u0) | (uu > u1) | (vv < v0) | (vv > v1)
    return float(np.abs(new.evaluate(uu[out], vv[out]) - old.evaluate(uu[out], vv[out])).max())
