"""Helpers of the experiment tests: small processes and specs over them."""

from __future__ import annotations

from pathlib import Path

from visurf.forms import default_tolerance_m, flat_patch
from visurf.tools import DeformationProcess, Locus, ProcessStep, save_process

#: Two axes over the process of :func:`make_process`: 3 x 2 variants.
GRID = """
[[axes]]
path = "steps[kind=trowel].tool.width_m"
values = [0.03, 0.05, 0.07]

[[axes]]
path = "steps[*].loci.offset_m"
values = [[0, 0, 0], [0, 0, -0.001]]
"""


def make_process(n_steps: int = 4, n_u: int = 12, loci: int = 3) -> DeformationProcess:
    """A plate pressed by a trowel and a push in turn, ``n_steps`` steps of ``loci`` samples."""
    plate = flat_patch(n_u, n_u, (3, 3), (0.2, 0.2), (0.0, 0.0, -0.01))
    tools = [
        {"kind": "trowel", "length_m": 0.03, "width_m": 0.05},
        {"kind": "push", "size_m": 0.04, "tip_radius_m": 0.005},
    ]
    steps = []
    for i in range(n_steps):
        x, y = -0.07 + 0.035 * (i % 5), -0.06 + 0.04 * (i // 5)
        samples = tuple(
            Locus((x, y + 0.004 * k, -0.0095 - 0.0005 * k), (0.0, 0.0, 0.0, 1.0), 0.1 * k)
            for k in range(loci)
        )
        steps.append(ProcessStep(tools[i % 2], samples))
    return DeformationProcess(plate, tuple(steps), default_tolerance_m(plate))


def write_spec(folder: Path, body: str, *, steps: int = 4, name: str = "spec.toml") -> Path:
    """A process file and a spec over it in ``folder``; the spec's base line comes first."""
    save_process(folder / "base.process.json", make_process(steps))
    path = folder / name
    path.write_text('base = { process = "base.process.json" }\n' + body, encoding="utf-8")
    return path
