"""A simulated 6-axis force/torque sensor node."""

from __future__ import annotations

import logging
import random

from canopen import objectdictionary

from .. import _od
from .._kinematics import Matrix3, rotate_transposed
from .._rigfile import NodeConfig, SimConfig
from ._node import SimNode

logger = logging.getLogger(__name__)


class SimSensor(SimNode):
    """Measures the hand's wrench at the handle, with Gaussian noise, as INTEGER16 counts.

    A sensor has no write path: it maps no RPDO. With ``frame: tool`` it reports
    in the handle's (rotating) frame, as a sensor bolted to the end effector does.
    Counts saturate at the INTEGER16 range. :meth:`stick` freezes the output (a
    stuck sensor keeps sending its last frame).
    """

    def __init__(
        self, config: NodeConfig, od: objectdictionary.ObjectDictionary, sim: SimConfig
    ) -> None:
        super().__init__(
            config.name, config.node_id, od, [*_od.WRENCH_OBJECTS, (_od.SENSOR_STATUS, 0)]
        )
        self.force_n_per_count = config.force_n_per_count
        self.torque_nm_per_count = config.torque_nm_per_count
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
            scaled = [
                (force_n[i] + self.force_noise_n * noise[i]) / self.force_n_per_count
                for i in range(3)
            ] + [
                (torque_nm[i] + self.torque_noise_nm * noise[3 + i]) / self.torque_nm_per_count
                for i in range(3)
            ]
            for obj, value in zip(_od.WRENCH_OBJECTS, scaled, strict=True):
                self.values[obj] = max(-32768, min(32767, round(value)))
