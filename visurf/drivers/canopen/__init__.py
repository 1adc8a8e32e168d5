"""The CANopen master for the 6-DOF haptic rig and its simulated twin.

Public surface:

- :func:`load_rig` / :class:`RigConfig`: the rig file (``configs/rig.yaml``).
- :func:`open_device`: backend (by ``rig.backend``) plus booted master, as an
  async context manager; :class:`CanopenMaster` for finer control.
- :class:`DeviceSample`: one cycle's measurements (SI units) with conversions to
  the shared Pose / Twist / Wrench / DeviceStatus messages.
- :class:`LatestValue`: the latest-value-wins sample subscription.
- CiA 402: :class:`State`, :class:`Command`, :func:`decode_statusword`.
- Bus load: :func:`bus_loads`, :func:`check_bus_load`, :func:`frame_bits`.
- The ``visurf can`` commands' work: :class:`BusTool` (scan, SDO, a node's PDOs),
  :func:`dump` (candump log), :func:`eds_report` (what a drive's EDS lacks).
- :func:`make_realtime`: SCHED_FIFO for the calling thread, where permitted;
  :func:`make_process_normal` back to normal scheduling; :func:`bounded_realtime`
  how long a real-time thread may run without blocking.
- The simulated rig (backend ``sim``): :class:`SimRig`, :class:`SimBackend` and
  the scripted hands :class:`ForceScript` and :class:`TrajectoryHand`, imported
  from :mod:`visurf.drivers.canopen._sim` only on first use (module
  ``__getattr__``, :func:`visurf._plugins.lazy_attributes`), so the hardware path
  never loads the simulator.
"""

from visurf._plugins import lazy_attributes

from ._asyncio_bridge import LatestValue, NodeLocks
from ._backends import HardwareBackend, backend_class, default_backends, open_device
from ._busload import BusLoad, bus_loads, check_bus_load, frame_bits
from ._cia402 import Command, State, decode_statusword, device_transition, next_command
from ._clock import CycleClock
from ._cycle import CycleHook, DeviceCommand
from ._eds import Eds, EdsFiles, load_eds, read_eds
from ._emcy import EmcyRecord, describe_emcy
from ._mapping import PdoLayout, pdo_layouts
from ._master import CanopenMaster
from ._realtime import bounded_realtime, make_process_normal, make_realtime
from ._rigfile import load_rig, parse_rig
from ._rigmodel import (
    BusConfig,
    DeadMaster,
    EmcyPolicy,
    Identity,
    JointConfig,
    NodeConfig,
    PdoConfig,
    RigConfig,
    RigSettings,
    SdoWrite,
    SimConfig,
    WrenchAxis,
)
from ._sample import DeviceSample
from ._tools import (
    VALUE_TYPES,
    BusTool,
    NodeFound,
    PdoOnDevice,
    describe_pdo,
    describe_sdo_error,
    dump,
    eds_report,
    parse_object,
    parse_value,
    show_value,
    value_variable,
)
from ._vbus import FastVirtualBus

#: The simulator's public names, imported on first use (the hardware path never loads it).
__getattr__ = lazy_attributes(
    __name__,
    {
        name: f"visurf.drivers.canopen._sim:{name}"
        for name in ("ForceScript", "Hand", "SimBackend", "SimRig", "TrajectoryHand")
    },
)


__all__ = [
    "VALUE_TYPES",
    "BusConfig",
    "BusLoad",
    "BusTool",
    "CanopenMaster",
    "Command",
    "CycleClock",
    "CycleHook",
    "DeadMaster",
    "DeviceCommand",
    "DeviceSample",
    "Eds",
    "EdsFiles",
    "EmcyPolicy",
    "EmcyRecord",
    "FastVirtualBus",
    "ForceScript",
    "Hand",
    "HardwareBackend",
    "Identity",
    "JointConfig",
    "LatestValue",
    "NodeConfig",
    "NodeFound",
    "NodeLocks",
    "PdoConfig",
    "PdoLayout",
    "PdoOnDevice",
    "RigConfig",
    "RigSettings",
    "SdoWrite",
    "SimBackend",
    "SimConfig",
    "SimRig",
    "State",
    "TrajectoryHand",
    "WrenchAxis",
    "backend_class",
    "bounded_realtime",
    "bus_loads",
    "check_bus_load",
    "decode_statusword",
    "default_backends",
    "describe_emcy",
    "describe_pdo",
    "describe_sdo_error",
    "device_transition",
    "dump",
    "eds_report",
    "frame_bits",
    "load_eds",
    "load_rig",
    "make_process_normal",
    "make_realtime",
    "next_command",
    "open_device",
    "parse_object",
    "parse_rig",
    "parse_value",
    "pdo_layouts",
    "read_eds",
    "show_value",
    "value_variable",
]
