"""The force/torque sensor's objects, data types, scaling and units come from the rig
file: a sensor laid out as CiA 404 devices are maps without code changes."""

from __future__ import annotations

from typing import Any

import pytest
from canopen_rigs import CIA404_SENSOR, parse, rig_data, sim_of

from visurf.drivers.canopen import open_device
from visurf.drivers.canopen._sim import ForceScript
from visurf.errors import ConfigError

#: Forces as REAL32 process values in N, torques as INTEGER32 counts of 0.1 mN.m.
WRENCH = {
    "force_x": {"object": "0x6130:01", "unit": "N"},
    "force_y": {"object": "0x6130:02", "unit": "N"},
    "force_z": {"object": "0x6130:03", "unit": "N"},
    "torque_x": {"object": "0x9130:04", "scale": 0.1, "unit": "mNm"},
    "torque_y": {"object": "0x9130:05", "scale": 0.1, "unit": "mNm"},
    "torque_z": {"object": "0x9130:06", "scale": -0.1, "unit": "mNm"},  # mounted upside down
}


def _data() -> dict[str, Any]:
    data = rig_data()
    data["rig"]["cycle_hz"] = 250  # three 8-byte sensor TPDOs
    sensor = data["defaults"]["ft_sensor"]
    sensor["eds"] = str(CIA404_SENSOR)
    sensor["wrench"] = WRENCH
    sensor["tpdo"] = [
        ["0x6130:01", "0x6130:02"],
        ["0x6130:03", "0x9130:04"],
        ["0x9130:05", "0x9130:06"],
    ]
    data["nodes"]["ft_sensor"]["frame"] = "world"
    return data


async def test_a_cia404_sensor_maps_from_the_rig_file(rig_on_bus: Any) -> None:
    rig = rig_on_bus(parse(_data()))
    assert [a.si_per_count for a in rig.sensor.wrench] == pytest.approx(
        [1.0, 1.0, 1.0, 1e-4, 1e-4, -1e-4]
    )
    hand = ForceScript(((0.0, (1.5, -2.25, 3.0), (0.02, -0.01, 0.005)),))
    async with open_device(rig, clock=False, notifier_cycle_s=0.02, hand=hand) as master:
        sim = sim_of(master)
        sensor = sim.sensor
        assert sensor is not None
        sensor.force_noise_n = sensor.torque_noise_nm = 0.0
        for _ in range(5):
            sample = master.step()
        assert sample.force_n == pytest.approx((1.5, -2.25, 3.0), abs=1e-6)  # REAL32, N
        assert sample.torque_nm == pytest.approx((0.02, -0.01, 0.005), abs=1e-4)
        # on the device: REAL32 newtons and INTEGER32 counts of 0.1 mN.m (Tz negated)
        assert sensor.values[(0x6130, 1)] == pytest.approx(1.5)
        assert sensor.values[(0x9130, 4)] == 200 and sensor.values[(0x9130, 6)] == -50
        tpdos = [(p.cob_id, p.codec.format) for p in sensor.tpdos]
        assert tpdos == [(0x187, "<ff"), (0x287, "<fi"), (0x387, "<ii")]


def test_a_wrench_object_must_be_mapped_and_a_number() -> None:
    data = _data()
    data["defaults"]["ft_sensor"]["tpdo"] = [["0x6130:01", "0x6130:02"]]
    with pytest.raises(ConfigError) as info:
        parse(data)
    assert str(info.value).startswith(
        "test.yaml: $.nodes.ft_sensor.tpdo: its wrench needs 0x6130:03 (force_z), 0x9130:04, "
        "0x9130:05, 0x9130:06 mapped"
    )
    data = _data()
    data["defaults"]["ft_sensor"]["wrench"]["torque_x"]["unit"] = "lbf_in"
    with pytest.raises(ConfigError, match=r"wrench\.torque_x\.unit: expected 'Nm' or 'mNm' or"):
        parse(data)
