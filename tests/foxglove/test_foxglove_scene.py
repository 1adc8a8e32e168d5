"""The scene in Foxglove's schemas: GLB models that read back, entities and frames as stated."""

from __future__ import annotations

import io
import json
import math
import struct
from typing import Any

import numpy as np
import pytest
from foxglove_helpers import decode

from visurf import forms
from visurf.drawing import REGION_COLOR, SURFACE_COLOR, ViewModel, surface_mesh
from visurf.foxglove import (
    FRAME_DEVICE,
    FRAME_TOOL,
    FRAME_TRANSFORMS,
    FRAME_WORLD,
    LOG,
    SCENE_UPDATE,
    TOPIC_DEVICE,
    TOPIC_FORCE,
    TOPIC_TF,
    TOPIC_TOOL,
    Part,
    SceneEncoder,
    form_topic,
    glb_mesh,
    net_topic,
)
from visurf.messages import Contact, DeviceStatus, FormState, Pose

trimesh = pytest.importorskip("trimesh")

TROWEL = {"kind": "trowel", "length_m": 0.03, "width_m": 0.05}
REGION = ((0.3, 0.6), (0.2, 0.5))


def _plate() -> forms.BSplineSurface:
    plate = forms.flat_patch(12, 12, size_m=(0.2, 0.2))
    ctrl = np.array(plate.control_points)
    ctrl[4:8, 4:8, 2] -= 0.01  # a dent, so normals are not all +z
    return plate.with_control_points(ctrl)


def _gltf(glb: bytes) -> dict[str, Any]:
    """The JSON chunk of a GLB file (header 12 bytes, then the chunk's length and type)."""
    (length,) = struct.unpack_from("<I", glb, 12)
    document: dict[str, Any] = json.loads(glb[20 : 20 + length])
    return document


def _load(glb: bytes) -> list[trimesh.Trimesh]:
    scene = trimesh.load(io.BytesIO(glb), file_type="glb", process=False)
    return list(scene.geometry.values())


def test_glb_reads_back_with_trimesh_in_z_up_coordinates() -> None:
    plate = _plate()
    mesh = surface_mesh(plate, REGION, samples=(20, 24))
    inside = mesh.region_faces()
    glb = glb_mesh(
        mesh.points_m.reshape(-1, 3),
        (Part(mesh.faces[~inside], SURFACE_COLOR), Part(mesh.faces[inside], REGION_COLOR)),
        normals=mesh.normals.reshape(-1, 3),
    )
    assert glb[:4] == b"glTF" and int.from_bytes(glb[8:12], "little") == len(glb)
    parts = _load(glb)
    assert len(parts) == 2
    assert sum(len(p.faces) for p in parts) == len(mesh.faces)
    assert sorted(len(p.faces) for p in parts) == sorted([int(inside.sum()), int((~inside).sum())])
    # glTF is Y-up: (x, y, z) was written as (x, z, -y)
    back = parts[0].vertices
    z_up = np.column_stack((back[:, 0], -back[:, 2], back[:, 1]))
    lo, hi = mesh.bounds()
    assert np.allclose(z_up.min(0), lo, atol=1e-6) and np.allclose(z_up.max(0), hi, atol=1e-6)
    region = next(p for p in parts if len(p.faces) == inside.sum())
    color = np.asarray(region.visual.material.baseColorFactor) / 255.0
    assert np.allclose(color, REGION_COLOR, atol=1 / 255)
    # the normals are the B-spline's, not recomputed from the triangles
    # (both parts share the one vertex buffer)
    assert len(region.vertices) == mesh.points_m.shape[0] * mesh.points_m.shape[1]
    normals = region.vertex_normals
    z_normals = np.column_stack((normals[:, 0], -normals[:, 2], normals[:, 1]))
    assert np.allclose(z_normals, mesh.normals.reshape(-1, 3), atol=1e-6)


def test_glb_refuses_bad_input() -> None:
    with pytest.raises(ValueError, match="indices"):
        glb_mesh(np.zeros((3, 3)), (Part(np.array([0, 1, 3]), SURFACE_COLOR),))
    with pytest.raises(ValueError, match="finite"):
        glb_mesh(np.full((3, 3), np.nan), (Part(np.array([0, 1, 2]), SURFACE_COLOR),))


def _model() -> ViewModel:
    model = ViewModel(hardness_n=2.0, tool_spec=TROWEL)
    model.consume(FormState(1.0, "plate", 3, _plate(), region=REGION))
    model.consume(Pose(1.0, (0.01, -0.02, 0.03), (0.0, 0.0, math.sin(0.25), math.cos(0.25))))
    model.consume(
        Contact(
            1.0, "hand", "plate", True, 0.002, (0.0, 0.0, 1.0), (0.01, -0.02, 0.0), (0.0, 0.0, 2.0)
        )
    )
    model.consume(DeviceStatus(1.0, "enabled", cycle_hz=250.0))
    return model


def test_a_frame_holds_every_entity_in_its_frame() -> None:
    model = _model()
    out = {m.topic: m for m in SceneEncoder().frame(model, 1.5)}
    assert set(out) >= {form_topic("plate"), net_topic("plate"), TOPIC_TF, TOPIC_TOOL, TOPIC_FORCE}
    form = decode(SCENE_UPDATE, out[form_topic("plate")].payload)
    (entity,) = form.entities
    assert entity.id == "form/plate" and entity.frame_id == FRAME_WORLD
    (model_prim,) = entity.models
    assert model_prim.media_type == "model/gltf-binary" and (
        model_prim.scale.x,
        model_prim.scale.z,
    ) == (1, 1)
    assert len(_load(model_prim.data)) == 2  # the surface and its highlighted region
    assert len(entity.lines[0].points) > 8  # the region's outline
    net = decode(SCENE_UPDATE, out[net_topic("plate")].payload).entities[0]
    (lines,) = _load(net.models[0].data)  # line segments: trimesh reads them as a path
    assert len(lines.vertices) == 144
    (primitive,) = _gltf(net.models[0].data)["meshes"][0]["primitives"]
    accessor = _gltf(net.models[0].data)["accessors"][primitive["indices"]]
    assert primitive["mode"] == 1 and accessor["count"] == 2 * 2 * 11 * 12  # LINES, one pair each
    tf = decode(FRAME_TRANSFORMS, out[TOPIC_TF].payload)
    chain = [(t.parent_frame_id, t.child_frame_id) for t in tf.transforms]
    assert chain == [(FRAME_WORLD, FRAME_DEVICE), (FRAME_DEVICE, FRAME_TOOL)]
    assert tf.transforms[0].translation.y == pytest.approx(-0.02)
    assert tf.transforms[1].rotation.z == pytest.approx(math.sin(0.25))
    tool = decode(SCENE_UPDATE, out[TOPIC_TOOL].payload).entities[0]
    assert tool.frame_id == FRAME_TOOL and tool.frame_locked
    arrow = decode(SCENE_UPDATE, out[TOPIC_FORCE].payload).entities[0].arrows[0]
    assert arrow.pose.position.y == pytest.approx(-0.02)
    # the arrow's +x is turned onto +z (the force's direction)
    q = arrow.pose.orientation
    assert (q.y, q.w) == (pytest.approx(-math.sqrt(0.5)), pytest.approx(math.sqrt(0.5)))
    log = decode(LOG, out[TOPIC_DEVICE].payload)
    assert "device enabled" in log.message and "250 Hz" in log.message
    assert out[TOPIC_TF].log_time_ns == 1_500_000_000


def test_only_what_changed_is_sent_again() -> None:
    model = _model()
    encoder = SceneEncoder()
    encoder.frame(model, 1.0)
    model.consume(Pose(2.0, (0.02, 0.0, 0.03)))
    again = {m.topic for m in encoder.frame(model, 2.0)}
    assert form_topic("plate") not in again and TOPIC_TOOL not in again
    assert TOPIC_TF in again
    assert TOPIC_DEVICE not in again  # the same status is logged once
    full = {m.topic for m in encoder.frame(model, 2.1, full=True)}
    assert {form_topic("plate"), TOPIC_TOOL, TOPIC_DEVICE} <= full


def test_a_form_that_goes_away_is_deleted() -> None:
    model = _model()
    encoder = SceneEncoder()
    encoder.frame(model, 1.0)
    model.reset()
    out = {m.topic: m for m in encoder.frame(model, 2.0)}
    gone = decode(SCENE_UPDATE, out[form_topic("plate")].payload)
    assert [d.id for d in gone.deletions] == ["form/plate"]


def test_a_curve_is_drawn_as_lines() -> None:
    curve = forms.BSplineCurve(
        3, [0, 0, 0, 0, 0.5, 1, 1, 1, 1], [[0, 0], [1, 1], [2, -1], [3, 1], [4, 0]]
    )
    model = ViewModel()
    model.consume(FormState(0.0, "c", 1, curve, region=((0.2, 0.7),)))
    out = {m.topic: m for m in SceneEncoder().frame(model, 0.0)}
    entity = decode(SCENE_UPDATE, out[form_topic("c")].payload).entities[0]
    assert len(entity.lines) == 2 and not entity.models
