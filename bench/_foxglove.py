"""Foxglove view benchmarks: ``python -m bench foxglove`` (what the view node does per frame).

Each frame is what :class:`visurf.foxglove.FoxgloveViewNode` does when the
model changed: encode the changes (:class:`visurf.foxglove.SceneEncoder`)
and log every message to the SDK's channels of a running server (on
127.0.0.1, port 0, no viewer connected: the sending itself is the SDK's, on
its own threads).

* ``surface_frame``: a new state of a bicubic 32 x 32 net each frame, drawn
  at 64 x 64 samples (every knot among them): the whole frame the view node
  sends (the surface as a GLB model with its last region, the region's
  outline, the control net, the tool frames, the force and the HUD).
* ``surface_model``: the surface alone, side by side with its peer: as
  ViSurf sends it (tessellation, GLB with the B-spline's normals, one
  ``SceneUpdate``) and as Foxglove's indexed triangle list
  (``TriangleListPrimitive``: a point message per vertex and no normals, so
  it would be shaded flat), from the same tessellation, encoded and logged
  the same way; ``ratio_vs_triangle_list`` is peer time / ViSurf time,
  ``bytes_ratio_vs_triangle_list`` peer bytes / ViSurf bytes.
* ``pose_frame``: only the tool moves (the haptic stream's common case): the
  device and tool frames, the force and the HUD.
"""

from __future__ import annotations

import argparse
from typing import Any

from bench._frames import bumped_nets, median_s
from visurf.drawing import REGION_COLOR, SURFACE_COLOR, ViewModel, grid_faces, surface_mesh
from visurf.foxglove import (
    MEDIA_TYPE,
    Part,
    SceneEncoder,
    form_topic,
    glb_mesh,
    net_topic,
    schema_of,
)
from visurf.messages import Contact, FormState, Pose

NET = 32
SAMPLES = (64, 64)
REGION = ((0.35, 0.65), (0.35, 0.65))
TROWEL = {"kind": "trowel", "length_m": 0.03, "width_m": 0.05}


class _Sink:
    """The SDK's channels on a running server, one per topic, as the view node has them."""

    def __init__(self) -> None:
        import foxglove

        self._fg = foxglove
        self.context = foxglove.Context()
        self.server = foxglove.start_server(host="127.0.0.1", port=0, context=self.context)
        self.channels: dict[str, Any] = {}

    def log(self, topic: str, schema: str, payload: bytes, t_ns: int) -> None:
        channel = self.channels.get(topic)
        if channel is None:
            channel = self.channels[topic] = self._fg.Channel(
                topic, schema=schema_of(schema), message_encoding="protobuf", context=self.context
            )
        channel.log(payload, log_time=t_ns)

    def close(self) -> None:
        self.server.stop()


def run(args: argparse.Namespace) -> dict[str, Any]:
    n = 8 if getattr(args, "quick", False) else 40
    sink = _Sink()
    forms = bumped_nets(n + 1)
    encoder = SceneEncoder(samples=SAMPLES)
    model = ViewModel(hardness_n=2.0, tool_spec=TROWEL)
    model.consume(Pose(0.0, (0.0, 0.0, 0.01)))
    model.consume(FormState(0.0, "plate", 1, forms[0], region=REGION))
    encoder.frame(model, 0.0)  # the tool's model, once
    sizes: list[dict[str, int]] = []

    def surface_frame(k: int) -> None:
        t = 0.1 * (k + 1)
        model.consume(FormState(t, "plate", k + 2, forms[k + 1], region=REGION))
        model.consume(Pose(t, (0.001 * (k % 20), 0.0, 0.01)))
        model.consume(Contact(t, "hand", "plate", True, 0.002, point_m=(0.0, 0.0, 0.0),
                              resisting_force_n=(0.0, 0.0, 2.0)))  # fmt: skip
        out = encoder.frame(model, t)
        for m in out:
            sink.log(m.topic, m.schema_name, m.payload, m.log_time_ns)
        sizes.append({m.topic: len(m.payload) for m in out})

    surface_s = median_s(surface_frame, n)
    last = sizes[-1]
    frame_bytes = sum(last.values())
    model_bytes = last[form_topic("plate")]

    # The surface alone: ViSurf's GLB model and the peer's triangle list, from one tessellation.
    import foxglove.messages as fm

    faces = grid_faces(*SAMPLES).reshape(-1).tolist()
    origin = fm.Pose(position=fm.Vector3(), orientation=fm.Quaternion(w=1.0))
    model_sizes: list[int] = []
    peer_sizes: list[int] = []

    def entity(k: int, **primitive: Any) -> bytes:
        update = fm.SceneUpdate(
            entities=[fm.SceneEntity(id="form/plate", frame_id="world", **primitive)]
        )
        payload: bytes = update.encode()
        sink.log(f"/bench/{k % 2}", "foxglove.SceneUpdate", payload, k)
        return payload

    def glb_model(k: int) -> None:
        mesh = surface_mesh(forms[k + 1], REGION, samples=SAMPLES)
        inside = mesh.region_faces()
        glb = glb_mesh(
            mesh.points_m.reshape(-1, 3),
            (Part(mesh.faces[~inside], SURFACE_COLOR), Part(mesh.faces[inside], REGION_COLOR)),
            normals=mesh.normals.reshape(-1, 3),
        )
        model = fm.ModelPrimitive(pose=origin, scale=fm.Vector3(x=1.0, y=1.0, z=1.0),
                                  media_type=MEDIA_TYPE, data=glb)  # fmt: skip
        model_sizes.append(len(entity(0, models=[model])))

    def triangle_list(k: int) -> None:
        mesh = surface_mesh(forms[k + 1], REGION, samples=SAMPLES)
        pts = [fm.Point3(x=x, y=y, z=z) for x, y, z in mesh.points_m.reshape(-1, 3).tolist()]
        prim = fm.TriangleListPrimitive(pose=origin, points=pts, indices=faces,
                                        color=fm.Color(r=0.55, g=0.66, b=0.82, a=1.0))  # fmt: skip
        peer_sizes.append(len(entity(1, triangles=[prim])))

    model_s = median_s(glb_model, n)
    peer_s = median_s(triangle_list, n)

    def pose_frame(k: int) -> None:
        t = 100.0 + 0.01 * k
        model.consume(Pose(t, (0.001 * (k % 20), 0.0, 0.02)))
        out = encoder.frame(model, t)
        for m in out:
            sink.log(m.topic, m.schema_name, m.payload, m.log_time_ns)
        sizes.append({m.topic: len(m.payload) for m in out})

    pose_s = median_s(pose_frame, n)
    pose_bytes = sum(sizes[-1].values())
    sink.close()
    return {
        "suite": "foxglove",
        "cases": {
            "surface_frame": {
                "net": f"{NET}x{NET}",
                "samples": f"{SAMPLES[0]}x{SAMPLES[1]}",
                "visurf_s": surface_s,
                "bytes_per_frame": frame_bytes,
                "model_glb_bytes": model_bytes,
                "net_bytes": last[net_topic("plate")],
                "frames_per_s": 1.0 / surface_s,
            },
            "surface_model": {
                "visurf_s": model_s,
                "bytes": model_sizes[-1],
                "triangle_list_s": peer_s,
                "triangle_list_bytes": peer_sizes[-1],
                "ratio_vs_triangle_list": peer_s / model_s,
                "bytes_ratio_vs_triangle_list": peer_sizes[-1] / model_sizes[-1],
            },
            "pose_frame": {
                "visurf_s": pose_s,
                "bytes_per_frame": pose_bytes,
                "frames_per_s": 1.0 / pose_s,
            },
        },
    }
