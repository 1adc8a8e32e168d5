"""Bus load from the PDO configuration, and the refusal above the ceiling."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from visurf.drivers.canopen import CanopenMaster, frame_bits, load_rig, parse_rig
from visurf.errors import BusLoadError, ConfigError

CONFIGS = Path(__file__).resolve().parents[3] / "configs"


def test_frame_bits_closed_form() -> None:
    # 11-bit data frame: SOF 1 + ID 11 + RTR/IDE/r0 3 + DLC 4 + 8n + CRC 16 + ACK 2 + EOF 7 + IFS 3
    assert [frame_bits(n) for n in (0, 6, 8)] == [47, 95, 111]
    # worst-case stuffing: one stuff bit per 4 bits of the 34 + 8n stuffed bits after the first
    assert frame_bits(8, worst_case_stuffing=True) == 111 + 24
    with pytest.raises(ValueError, match=r"0\.\.8 data bytes"):
        frame_bits(9)


def test_default_rig_fits_at_500_hz_just_under_70_percent() -> None:
    master = CanopenMaster(load_rig(CONFIGS / "rig.yaml"))
    (load,) = master.bus_loads
    # SYNC 47 + 6 RPDO x 95 + 6 TPDO x 95 + 2 sensor TPDO x 95 = 1377 bit per cycle
    assert load.bits_per_cycle == 1377 and load.frames_per_cycle == 15
    # + 7 node heartbeats and the master's own, 55 bit each at 10 Hz
    assert load.load_fraction == pytest.approx((1377 * 500 + 8 * 55 * 10) / 1e6)
    assert load.load_fraction < 0.70


def test_1_khz_on_one_bus_is_refused_when_the_rig_file_is_loaded() -> None:
    data = yaml.safe_load((CONFIGS / "rig.yaml").read_text())
    data["rig"]["cycle_hz"] = 1000
    with pytest.raises(ConfigError) as info:
        parse_rig(data, source="rig.yaml", base_dir=str(CONFIGS))
    assert isinstance(info.value, BusLoadError)  # a ConfigError: the CLI exits 2
    text = str(info.value)
    assert text.startswith("rig.yaml: $.buses.can0: bus can0 would be loaded 138.1 %")
    assert "\n" not in text
    assert "ceiling of 70 %" in text
    assert "lower rig.cycle_hz to at most 505 Hz" in text
    assert "split the nodes over two buses" in text
    # a rig changed after loading is checked again by the master
    with pytest.raises(BusLoadError, match=r"would be loaded 138\.1 %"):
        CanopenMaster(load_rig(CONFIGS / "rig.yaml").replace(cycle_hz=1000.0))


def test_the_ceiling_and_worst_case_stuffing_are_configurable() -> None:
    rig = load_rig(CONFIGS / "rig.yaml")
    with pytest.raises(BusLoadError, match="ceiling of 60 %"):
        CanopenMaster(rig.replace(bus_load_ceiling=0.60))
    with pytest.raises(BusLoadError):
        CanopenMaster(rig.replace(bit_stuffing="worst_case"))
    assert CanopenMaster(rig.replace(cycle_hz=250.0, bit_stuffing="worst_case")).bus_loads


def test_split_rig_carries_800_hz_on_two_buses() -> None:
    master = CanopenMaster(load_rig(CONFIGS / "rig_split.yaml"))
    loads = {load.bus: load for load in master.bus_loads}
    assert loads["can0"].bits_per_cycle == 47 + 6 * 95
    assert loads["can1"].bits_per_cycle == 47 + 8 * 95
    assert all(load.load_fraction < 0.70 for load in loads.values())
