"""Fixtures for the export tests: every case of :mod:`export_cases` in turn."""

from __future__ import annotations

import pytest
from export_cases import CURVES, SURFACES

from visurf.forms import BSplineCurve, BSplineSurface


@pytest.fixture(params=sorted(SURFACES))
def surface(request: pytest.FixtureRequest) -> BSplineSurface:
    """Each test surface in turn."""
    return SURFACES[request.param]


@pytest.fixture(params=sorted(CURVES))
def curve(request: pytest.FixtureRequest) -> BSplineCurve:
    """Each test curve in turn."""
    return CURVES[request.param]
