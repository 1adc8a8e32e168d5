"""``visurf demo``: the main job.

Until the full system demo lands (issue 7), this runs a short geometry demo:
it builds a bicubic patch, refines it where a push will happen, bends the
refined region, checks that the shape outside it did not move, and writes the
forms as ``visurf.form`` JSON files into an output folder it names.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from visurf.forms import flat_patch, load_form, save_form


def register(subparsers: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    parser = subparsers.add_parser("demo", help="run the main demo job", description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("visurf-out"), help="output folder")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    start = time.perf_counter()
    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    patch = flat_patch(8, 8, degree=(3, 3), size_m=(0.2, 0.2))
    # RDDM: knots at the region bounds and inside it, so that some control points
    # supports lie wholly in [0.4, 0.6]^2; only those move.
    region_knots = np.linspace(0.4, 0.6, 11)
    refined = patch.refine(region_knots, "u").refine(region_knots, "v")
    us = np.linspace(0.0, 1.0, 65)
    moved = refined.control_points.copy()
    ku, kv = refined.knots
    p, q = refined.degree
    in_u = np.array([ku[i] >= 0.4 and ku[i + p + 1] <= 0.6 for i in range(refined.shape[0])])
    in_v = np.array([kv[j] >= 0.4 and kv[j + q + 1] <= 0.6 for j in range(refined.shape[1])])
    inside = in_u[:, None] & in_v[None, :]
    moved[..., 2] = np.where(inside, -0.01, 0.0)
    pushed = refined.with_control_points(moved)
    before, after = refined.evaluate_grid(us, us), pushed.evaluate_grid(us, us)
    outside = (us[:, None] < 0.4) | (us[:, None] > 0.6) | (us[None, :] < 0.4) | (us[None, :] > 0.6)
    drift = float(np.abs(after[outside] - before[outside]).max())
    files = [save_form(out / "initial.json", patch), save_form(out / "pushed.json", pushed)]
    if load_form(files[1]) != pushed:
        print("visurf demo: error: the saved form did not read back identically")
        return 1
    print("visurf demo: geometry demo (the full rig demo arrives with the viz/CLI work)")
    print(f"  patch {patch.shape} control points -> refined {refined.shape}")
    print(
        f"  pushed {int(inside.sum())} control points 10 mm down; deepest point "
        f"{1000 * float(after[..., 2].min()):.2f} mm; change outside the region {drift:.1e} m"
    )
    print(f"  wrote: {', '.join(str(f) for f in files)}")
    print(f"  took {time.perf_counter() - start:.2f} s")
    return 0
