"""Bus-load computation from the PDO configuration, and the refusal above a ceiling.

A classic CAN data frame with an 11-bit identifier and ``n`` data bytes is
``47 + 8 n`` bits on the wire including the 3-bit interframe space (SOF 1, ID 11,
RTR 1, IDE 1, r0 1, DLC 4, data, CRC 15, CRC delimiter 1, ACK 2, EOF 7, IFS 3).
Bit stuffing adds at most ``floor((34 + 8 n - 1) / 4)`` bits; ``bit_stuffing:
worst_case`` in the rig file counts them, ``none`` (the default) uses nominal
lengths. Every cycle carries one SYNC (0 bytes), every RPDO and every TPDO;
heartbeats add ``1 byte`` frames: every node's at the producer period, and the
master's own (``rig.master_heartbeat_ms``) on every bus.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Mapping
from dataclasses import dataclass

from visurf.errors import BusLoadError

from ._mapping import PdoLayout
from ._rigmodel import RigConfig

logger = logging.getLogger(__name__)


def frame_bits(data_bytes: int, *, worst_case_stuffing: bool = False) -> int:
    """Bits one standard-identifier data frame occupies, interframe space included.

    Args:
        data_bytes: data length 0..8.
        worst_case_stuffing: add the largest possible number of stuff bits.

    Raises:
        ValueError: ``data_bytes`` is outside 0..8.
    """
    if not 0 <= data_bytes <= 8:
        raise ValueError(f"a classic CAN frame carries 0..8 data bytes (got {data_bytes})")
    bits = 47 + 8 * data_bytes
    if worst_case_stuffing:
        bits += (34 + 8 * data_bytes - 1) // 4
    return bits


@dataclass(frozen=True, slots=True)
class BusLoad:
    """The traffic the configuration puts on one bus.

    Attributes:
        bus: the bus's name.
        bitrate: its bit rate, bit/s.
        frames_per_cycle: SYNC + PDO frames in one cycle.
        bits_per_cycle: bits of those frames, per cycle.
        bits_per_s: cyclic bits per second plus heartbeats.
        load_fraction: ``bits_per_s / bitrate``.
        max_cycle_hz: highest cycle rate under the ceiling with this mapping.
    """

    bus: str
    bitrate: int
    frames_per_cycle: int
    bits_per_cycle: int
    bits_per_s: float
    load_fraction: float
    max_cycle_hz: float


def bus_loads(
    rig: RigConfig, layouts: Mapping[str, tuple[tuple[PdoLayout, ...], tuple[PdoLayout, ...]]]
) -> tuple[BusLoad, ...]:
    """The load of every bus of ``rig``.

    Args:
        rig: the rig.
        layouts: per node name, its ``(rpdo_layouts, tpdo_layouts)``.
    """
    stuffing = rig.bit_stuffing == "worst_case"
    heartbeat_bits = frame_bits(1, worst_case_stuffing=stuffing)
    loads = []
    for bus in rig.buses:
        nodes = [n for n in rig.nodes if n.bus == bus.name]
        frames = 1
        bits = frame_bits(0, worst_case_stuffing=stuffing)
        for node in nodes:
            rx, tx = layouts[node.name]
            for layout in (*rx, *tx):
                frames += 1
                bits += frame_bits(layout.size_bytes, worst_case_stuffing=stuffing)
        background = len(nodes) * heartbeat_bits * 1000.0 / rig.heartbeat_producer_ms
        if rig.master_heartbeat_ms:
            background += heartbeat_bits * 1000.0 / rig.master_heartbeat_ms
        per_s = bits * rig.cycle_hz + background
        max_hz = max(0.0, (rig.bus_load_ceiling * bus.bitrate - background) / bits)
        loads.append(
            BusLoad(
                bus=bus.name,
                bitrate=bus.bitrate,
                frames_per_cycle=frames,
                bits_per_cycle=bits,
                bits_per_s=per_s,
                load_fraction=per_s / bus.bitrate,
                max_cycle_hz=max_hz,
            )
        )
    return tuple(loads)


def check_bus_load(
    rig: RigConfig, layouts: Mapping[str, tuple[tuple[PdoLayout, ...], tuple[PdoLayout, ...]]]
) -> tuple[BusLoad, ...]:
    """Compute the bus loads and refuse a configuration above ``rig.bus_load_ceiling``.

    Returns:
        The load of every bus (when all are under the ceiling).

    Raises:
        BusLoadError: a bus is over the ceiling (a :class:`~visurf.errors.ConfigError`:
            one line naming the rig file, the bus's path and the reason); the
            message gives its load and the highest cycle rate that fits, and
            names the other remedies.
    """
    loads = bus_loads(rig, layouts)
    for load in loads:
        logger.info(
            "bus %s: %d frames, %d bit per cycle, %.1f %% of %d bit/s at %.0f Hz",
            load.bus,
            load.frames_per_cycle,
            load.bits_per_cycle,
            100 * load.load_fraction,
            load.bitrate,
            rig.cycle_hz,
        )
        if load.load_fraction > rig.bus_load_ceiling:
            raise BusLoadError(
                f"{rig.source}: $.buses.{load.bus}: bus {load.bus} would be loaded {100 * load.load_fraction:.1f} % "
                f"({load.frames_per_cycle} frames = {load.bits_per_cycle} bit per cycle at "
                f"{rig.cycle_hz:g} Hz on {load.bitrate / 1000:g} kbit/s), above the ceiling of "
                f"{100 * rig.bus_load_ceiling:.0f} %; lower rig.cycle_hz to at most "
                f"{math.floor(load.max_cycle_hz)} Hz, map fewer or smaller objects, raise the bitrate, "
                "or split the nodes over two buses (see configs/rig_split.yaml)"
            )
    return loads
