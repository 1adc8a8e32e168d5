"""A simulated 6-axis force/torque sensor node."""

from __future__ import annotations

import logging
import random

from .. import _od
from .._eds import Eds
from .._kinematics import Matrix3, rotate_transposed
from .._mapping import is_float
from .._pdo import Field, bit_length, value_range
from .._rigmodel import NodeConfig, SimConfig
from ._node import SimNode

logger = logging.getLogger(__name__)


class SimSensor(SimNode):
    """Measures the hand's wrench at the handle, with Gaussian noise, in its objects' units.

    The rig file's ``wrench`` says which object holds which axis and how its
    value scales to N or N·m; the EDS gives each object's data type. The
    sensor writes ``SI / si_per_count`` there: rounded and saturated at the
    type's range for an integer object, as is for a REAL32 / REAL64 one. A
    sensor has no write path: it maps no RPDO. With ``frame: tool`` it reports
    in the handle's (rotating) frame, as a sensor bolted to the end effector
    does. :meth:`stick` freezes the output (a stuck sensor keeps sending its
    last frame).
    """

    def __init__(
        self, config: NodeConfig, eds: Eds, sim: SimConfig, **node_options: object
    ) -> None:
        objects = [axis.object for axis in config.wrench]
        super().__init__(
            config.name,
            config.node_id,
            eds,
            [*objects, (_od.SENSOR_STATUS, 0)],
            **node_options,  # type: ignore[arg-type]
        )
        self.axes = []
        for axis in config.wrench:
            var = eds.variable(*axis.object)
            data_type = (var.data_type if var is not None else None) or 0
            bits = bit_length(data_type) or 32
            field = Field(axis.object[0], axis.object[1], data_type, bits)
            bounds = value_range(data_type) or (-float("inf"), float("inf"))
            self.axes.append((axis.object, axis.si_per_count, is_float(field), bounds))
        self.tool_frame = config.sensor_frame == "tool"
        self.force_noise_n = sim.force_noise_n
        self.torque_noise_nm = sim.torque_noise_nm
        # random.Random, not numpy: numpy's generators release the GIL while they
        # fill, and in lockstep this runs on the cycle thread, which would then
        # wait a whole switch interval to get the GIL back from the event loop.
        self.rng = random.Random(sim.seed)
        self.stuck = False

    def stick(self, stuck: bool = True) -> None:
        """Fault injection: freeze (or release) the reported wrench."""
        with self.lock:
            self.stuck = stuck

    def step(
        self, force_n: tuple[float, ...], torque_nm: tuple[float, ...], rotation: Matrix3
    ) -> None:
        """Sample a world-frame wrench; ``rotation`` is the handle's orientation."""
        with self.lock:
            if self.stuck:
                return
            if self.tool_frame:
                force_n = rotate_transposed(rotation, force_n)
                torque_nm = rotate_transposed(rotation, torque_nm)
            gauss = self.rng.gauss
            noise = [gauss(0.0, 1.0) for _ in range(6)]
            wrench = [force_n[i] + self.force_noise_n * noise[i] for i in range(3)] + [
                torque_nm[i] + self.torque_noise_nm * noise[3 + i] for i in range(3)
            ]
            for (obj, scale, floating, (low, high)), value in zip(self.axes, wrench, strict=True):
                raw = value / scale
                self.values[obj] = max(low, min(high, raw if floating else round(raw)))
