"""Visualization benchmarks: ``python -m bench viz`` (headless, EGL through Mesa).

Cases, each at 640 x 480 on one shared offscreen canvas:

* ``surface_update``: a new FormState of a 32 x 32 bicubic surface per frame
  (the form actor's output while sculpting), through the ViewModel and
  FormView: tessellation 48 x 48 with B-spline normals, upload, draw, read
  back. The peer is vispy's standard path for the same frame: the same grid
  of points evaluated and handed to a Mesh visual whose normals vispy derives
  from the triangles (``MeshData``), drawn on the same canvas.
  ``ratio_vs_vispy_meshdata`` is peer time / ViSurf time (larger is better).
* ``pose_update``: only the tool moves (a new Pose per frame), the haptic
  stream's common case, with the surface, trowel and HUD drawn;
  ``frames_per_s`` is what a viewer can show.
"""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np

from bench._frames import bumped_nets, median_s
from visurf.drawing import ViewModel
from visurf.messages import FormState, Pose, SelectTool
from visurf.viz import OffscreenRenderer

SIZE = (640, 480)
SAMPLES = 48


def run(args: argparse.Namespace) -> dict[str, Any]:
    n = 8 if getattr(args, "quick", False) else 40
    renderer = OffscreenRenderer(SIZE, samples=SAMPLES)
    view = renderer.view
    forms = bumped_nets(n)
    model = ViewModel()
    model.consume(FormState(0.0, "s", 1, forms[0]))
    view.hud.visible = False  # both sides draw one surface and nothing else
    renderer.render(model)  # compile shaders, frame the camera

    def visurf_surface(k: int) -> None:
        model.consume(FormState(0.0, "s", k + 2, forms[k]))
        view.update(model)
        view.render()

    visurf_s = median_s(visurf_surface, n)

    # Peer: vispy's own mesh path on the same canvas and camera, ours cleared.
    from vispy import scene
    from vispy.geometry import MeshData

    from visurf.drawing import grid_faces

    view.auto_frame = False
    view.clear()
    us = vs = np.linspace(0.0, 1.0, SAMPLES)
    faces = grid_faces(SAMPLES, SAMPLES)
    peer = scene.visuals.Mesh(shading="smooth", parent=view.view.scene)

    def vispy_surface(k: int) -> None:
        pts = forms[k].evaluate_grid(us, vs).reshape(-1, 3).astype(np.float32)
        peer.set_data(meshdata=MeshData(vertices=pts, faces=faces))
        view.render()

    vispy_surface(0)
    peer_s = median_s(vispy_surface, n)
    peer.parent = None

    view.auto_frame = True
    view.hud.visible = True
    model.consume(SelectTool(0.0, {"kind": "trowel", "length_m": 0.05, "width_m": 0.02}))
    renderer.render(model)

    def pose_frame(k: int) -> None:
        model.consume(Pose(0.01 * k, (0.001 * (k % 20), 0.0, 0.02)))
        view.update(model)
        view.render()

    pose_s = median_s(pose_frame, n)
    renderer.close()
    return {
        "suite": "viz",
        "cases": {
            "surface_update": {
                "visurf_s": visurf_s,
                "vispy_meshdata_s": peer_s,
                "ratio_vs_vispy_meshdata": peer_s / visurf_s,
                "frames_per_s": 1.0 / visurf_s,
            },
            "pose_update": {"visurf_s": pose_s, "frames_per_s": 1.0 / pose_s},
        },
    }
