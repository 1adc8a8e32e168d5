"""The README's pictures, from a fresh ``make demo`` (``python docs/make_figures.py [visurf-out]``).

* ``docs/demo.png``: the demo's ``after.png``;
* ``docs/session.png``: the demo's ``session.png`` (``visurf plot``);
* ``docs/foxglove.png``: what the ``/foxglove/*`` channels of ``demo.mcap``
  carry at the end of the run, decoded with the schemas written in the file
  (``mcap-protobuf-support``) and drawn headless: the surface and the tool
  from their GLB models, the control net, the region's outline, the force
  arrow, the frames and the HUD text, as Foxglove's 3D panel gets them. (It
  is not a screenshot of the Foxglove app, which needs a network this
  machine does not have.)
"""

from __future__ import annotations

import io
import json
import shutil
import struct
import sys
from pathlib import Path
from typing import Any

import numpy as np
import trimesh
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory
from scipy.spatial.transform import Rotation

from visurf.drawing import BACKGROUND, arrow_glyph
from visurf.foxglove import TOPIC_FORCE, TOPIC_HUD, TOPIC_TF, TOPIC_TOOL, form_topic, net_topic
from visurf.viz import use_backend

DOCS = Path(__file__).resolve().parent
SIZE = (800, 600)


def latest(path: Path) -> dict[str, Any]:
    """The last decoded message of every protobuf channel."""
    out: dict[str, Any] = {}
    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        channels = summary.channels.values() if summary is not None else ()
        topics = [c.topic for c in channels if c.message_encoding == "protobuf"]
        for _schema, channel, _message, proto in reader.iter_decoded_messages(topics=topics):
            out[channel.topic] = proto
    return out


def z_up(points: np.ndarray) -> np.ndarray:
    """glTF's Y-up points back in the Z-up world: (x, y, z) <- (x, -z, y)."""
    return np.column_stack((points[:, 0], -points[:, 2], points[:, 1]))


def glb_parts(data: bytes) -> list[tuple[Any, tuple[float, ...]]]:
    """The geometries of a GLB model with their colours."""
    scene = trimesh.load(io.BytesIO(data), file_type="glb", process=False)
    parts = []
    for geom in scene.geometry.values():
        material = getattr(getattr(geom, "visual", None), "material", None)
        rgba = getattr(material, "baseColorFactor", None)
        color = tuple(np.asarray(rgba, float) / 255.0) if rgba is not None else (0.5, 0.8, 0.5, 1.0)
        parts.append((geom, color))
    return parts


def glb_segments(data: bytes) -> np.ndarray:
    """The line segments of a GLB model of LINES (the control net), (2K, 3), Z-up."""
    (length,) = struct.unpack_from("<I", data, 12)
    doc = json.loads(data[20 : 20 + length])
    binary = data[20 + length + 8 :]

    def accessor(k: int) -> np.ndarray:
        acc = doc["accessors"][k]
        view = doc["bufferViews"][acc["bufferView"]]
        dtype = {5126: "<f4", 5123: "<u2", 5125: "<u4"}[acc["componentType"]]
        width = 3 if acc["type"] == "VEC3" else 1
        raw = binary[view["byteOffset"] : view["byteOffset"] + view["byteLength"]]
        return np.frombuffer(raw, dtype=dtype).reshape(-1, width)

    (primitive,) = doc["meshes"][0]["primitives"]
    points = z_up(accessor(primitive["attributes"]["POSITION"]).astype(float))
    return points[accessor(primitive["indices"]).reshape(-1)]


def pose_of(transforms: Any) -> tuple[np.ndarray, Rotation]:
    """world -> tool: the device's translation, then the tool's rotation."""
    move = transforms.transforms[0].translation
    turn = transforms.transforms[1].rotation
    return np.array([move.x, move.y, move.z]), Rotation.from_quat([turn.x, turn.y, turn.z, turn.w])


def draw(messages: dict[str, Any], form_id: str, out: Path) -> None:
    use_backend(headless=True)
    from vispy import scene

    canvas = scene.SceneCanvas(size=SIZE, show=False, bgcolor=BACKGROUND)
    view = canvas.central_widget.add_view()
    view.camera = scene.TurntableCamera(fov=30.0, elevation=35.0, azimuth=-50.0)
    form = messages[form_topic(form_id)].entities[0]
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for geom, color in glb_parts(form.models[0].data):
        verts = z_up(np.asarray(geom.vertices))
        lo, hi = np.minimum(lo, verts.min(0)), np.maximum(hi, verts.max(0))
        mesh = scene.visuals.Mesh(vertices=verts, faces=np.asarray(geom.faces), color=color,
                                  shading="smooth", parent=view.scene)  # fmt: skip
        mesh.shading_filter.shininess = 40.0
    for line in form.lines:
        pts = np.array([[p.x, p.y, p.z] for p in line.points])
        c = line.color
        scene.visuals.Line(pos=pts, color=(c.r, c.g, c.b, c.a), width=2.0, parent=view.scene)
    net = messages[net_topic(form_id)].entities[0]
    c = net.models[0].color
    scene.visuals.Line(pos=glb_segments(net.models[0].data), connect="segments",
                       color=(c.r, c.g, c.b, 0.35), width=1.0, parent=view.scene)  # fmt: skip
    if TOPIC_TF in messages and TOPIC_TOOL in messages:
        at, turn = pose_of(messages[TOPIC_TF])
        for geom, color in glb_parts(messages[TOPIC_TOOL].entities[0].models[0].data):
            verts = turn.apply(z_up(np.asarray(geom.vertices))) + at
            scene.visuals.Mesh(vertices=verts, faces=np.asarray(geom.faces), color=color,
                               shading="flat", parent=view.scene)  # fmt: skip
    force = messages.get(TOPIC_FORCE)
    if force is not None and force.entities:
        arrow = force.entities[0].arrows[0]
        q = arrow.pose.orientation
        direction = Rotation.from_quat([q.x, q.y, q.z, q.w]).apply([1.0, 0.0, 0.0])
        length = arrow.shaft_length + arrow.head_length
        p = arrow.pose.position
        glyph = arrow_glyph((p.x, p.y, p.z), direction * length, radius_m=arrow.shaft_diameter / 2)
        scene.visuals.Mesh(vertices=glyph.vertices_m, faces=glyph.faces, color=glyph.color,
                           shading="smooth", parent=view.scene)  # fmt: skip
    hud = messages.get(TOPIC_HUD)
    lines = hud.entities[0].texts[0].text.split("\n") if hud is not None else []
    lines.insert(0, "Foxglove channels of demo.mcap (/foxglove/*), decoded")
    for k, text in enumerate(lines):
        scene.visuals.Text(text, color="white", font_size=9.0, anchor_x="left",
                           pos=(8, 14 + 16 * k), parent=canvas.scene)  # fmt: skip
    pad = 1e-3
    view.camera.set_range(x=(lo[0] - pad, hi[0] + pad), y=(lo[1] - pad, hi[1] + pad),
                          z=(lo[2] - pad, hi[2] + pad), margin=0.08)  # fmt: skip
    from PIL import Image

    Image.fromarray(canvas.render(alpha=False)).save(out)


def main(argv: list[str]) -> int:
    folder = Path(argv[1]) if len(argv) > 1 else Path("visurf-out")
    shutil.copyfile(folder / "after.png", DOCS / "demo.png")
    shutil.copyfile(folder / "session.png", DOCS / "session.png")
    draw(latest(folder / "demo.mcap"), "plate", DOCS / "foxglove.png")
    print(f"wrote {DOCS / 'demo.png'}, {DOCS / 'session.png'}, {DOCS / 'foxglove.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
