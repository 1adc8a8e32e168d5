"""glTF 2.0 binary (GLB) meshes for Foxglove's ``ModelPrimitive``: a few numpy arrays to bytes.

One mesh, its vertices shared by several primitives (triangles, lines, line
strips), each with its own material: the surface and its highlighted region
are two primitives over one vertex buffer, so the highlight costs no colour
per vertex. Positions and normals are float32, indices uint16 when the
vertices allow (uint32 beyond 65,535), as glTF's core profile requires.

Written here rather than with trimesh's exporter: trimesh always writes
32-bit indices and builds a scene graph per call, and a view that streams up
to 30 frames a second wants the smallest file and the least work (the tests
read the files back with trimesh's loader, an independent implementation).

glTF is Y-up by its specification and Foxglove turns a glTF model from Y-up
to its Z-up frames; ViSurf's frames are Z-up, so points go in as
``(x, z, -y)`` (a rotation by -90 degrees about x, normals alike) and come
out where they belong.
"""

from __future__ import annotations

import json
import struct
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
import numpy.typing as npt

from visurf.drawing import Rgba

GLB_MAGIC = 0x46546C67  # "glTF"
GLB_VERSION = 2
CHUNK_JSON = 0x4E4F534A  # "JSON"
CHUNK_BIN = 0x004E4942  # "BIN\0"
MEDIA_TYPE = "model/gltf-binary"

_FLOAT = 5126
_UINT16 = 5123
_UINT32 = 5125
_ARRAY_BUFFER = 34962
_ELEMENT_ARRAY_BUFFER = 34963
_MODES = {"lines": 1, "line_strip": 3, "triangles": 4}

Mode = Literal["triangles", "lines", "line_strip"]


@dataclass(frozen=True, slots=True)
class Part:
    """One primitive of the mesh: indices into the shared vertices, drawn in one colour.

    Attributes:
        indices: vertex indices, any shape (flattened; triangles by threes,
            lines by twos, a line strip in order).
        color: RGBA in [0, 1] (alpha < 1 is drawn blended).
        mode: ``"triangles"``, ``"lines"`` or ``"line_strip"``.
        double_sided: whether triangles are seen from both sides.
    """

    indices: npt.NDArray[np.integer]
    color: Rgba
    mode: Mode = "triangles"
    double_sided: bool = True


def to_y_up(points: npt.ArrayLike) -> npt.NDArray[np.float32]:
    """Z-up points or normals (N, 3) in glTF's Y-up axes, float32: ``(x, z, -y)``."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    out = np.empty(p.shape, dtype=np.float32)
    out[:, 0], out[:, 1], out[:, 2] = p[:, 0], p[:, 2], -p[:, 1]
    return out


def _pad(data: bytes, fill: bytes) -> bytes:
    return data + fill * (-len(data) % 4)


def glb_mesh(
    positions_m: npt.ArrayLike,
    parts: Sequence[Part],
    normals: npt.ArrayLike | None = None,
) -> bytes:
    """A GLB file of one mesh: shared vertices (Z-up, metres) and its parts.

    Args:
        positions_m: vertices, shape (N, 3), Z-up, metres.
        parts: the primitives; a part with no indices is left out.
        normals: unit vertex normals (N, 3), Z-up, or None (a viewer then
            shades triangles flat).

    Returns:
        The ``.glb`` bytes (media type :data:`MEDIA_TYPE`).

    Raises:
        ValueError: for positions that are not (N, 3) with N >= 1, normals of
            another shape, non-finite values, or an index out of range.
    """
    pos = to_y_up(positions_m)
    n = pos.shape[0]
    if np.asarray(positions_m).ndim != 2 or n == 0:
        raise ValueError(f"positions_m must be (N, 3) with N >= 1, got {np.shape(positions_m)}")
    if not np.all(np.isfinite(pos)):
        raise ValueError("positions_m must be finite")
    index_type, index_dtype = (_UINT16, "<u2") if n <= 0xFFFF else (_UINT32, "<u4")
    blobs: list[bytes] = []
    views: list[dict[str, object]] = []
    accessors: list[dict[str, object]] = []
    offset = 0

    def add(blob: bytes, target: int, accessor: dict[str, object]) -> int:
        nonlocal offset
        views.append({"buffer": 0, "byteOffset": offset, "byteLength": len(blob), "target": target})
        padded = _pad(blob, b"\0")
        blobs.append(padded)
        offset += len(padded)
        accessors.append({"bufferView": len(views) - 1, **accessor})
        return len(accessors) - 1

    attributes = {
        "POSITION": add(
            pos.tobytes(),
            _ARRAY_BUFFER,
            {
                "componentType": _FLOAT,
                "count": n,
                "type": "VEC3",
                "min": pos.min(axis=0).tolist(),
                "max": pos.max(axis=0).tolist(),
            },
        )
    }
    if normals is not None:
        nrm = to_y_up(normals)
        if nrm.shape != pos.shape or not np.all(np.isfinite(nrm)):
            raise ValueError(f"normals must be finite, shape {pos.shape}, got {np.shape(normals)}")
        attributes["NORMAL"] = add(
            nrm.tobytes(), _ARRAY_BUFFER, {"componentType": _FLOAT, "count": n, "type": "VEC3"}
        )
    primitives, materials = [], []
    for k, part in enumerate(parts):
        idx = np.asarray(part.indices).reshape(-1)
        if idx.size == 0:
            continue
        if idx.min() < 0 or idx.max() >= n:
            raise ValueError(
                f"parts[{k}]: indices must lie in [0, {n}), got {idx.min()}..{idx.max()}"
            )
        acc = add(
            idx.astype(index_dtype).tobytes(),
            _ELEMENT_ARRAY_BUFFER,
            {"componentType": index_type, "count": int(idx.size), "type": "SCALAR"},
        )
        material: dict[str, object] = {
            "pbrMetallicRoughness": {
                "baseColorFactor": [float(c) for c in part.color],
                "metallicFactor": 0.0,
                "roughnessFactor": 0.6,
            },
            "doubleSided": part.double_sided,
        }
        if part.color[3] < 1.0:
            material["alphaMode"] = "BLEND"
        materials.append(material)
        primitives.append(
            {
                "attributes": attributes,
                "indices": acc,
                "material": len(materials) - 1,
                "mode": _MODES[part.mode],
            }
        )
    document = {
        "asset": {"version": "2.0", "generator": "visurf"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": primitives}],
        "materials": materials,
        "accessors": accessors,
        "bufferViews": views,
        "buffers": [{"byteLength": offset}],
    }
    text = _pad(json.dumps(document, separators=(",", ":")).encode(), b" ")
    binary = b"".join(blobs)
    total = 12 + 8 + len(text) + 8 + len(binary)
    return b"".join(
        (
            struct.pack("<III", GLB_MAGIC, GLB_VERSION, total),
            struct.pack("<II", len(text), CHUNK_JSON),
            text,
            struct.pack("<II", len(binary), CHUNK_BIN),
            binary,
        )
    )
