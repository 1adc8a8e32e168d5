"""Device drivers at the edge of ViSurf.

- :mod:`visurf.drivers.canopen`: the CANopen master for the 6-DOF haptic rig and
  the simulated rig that speaks real CANopen on a virtual bus.
- :mod:`visurf.drivers.haptics`: the haptic loop run in the master's cycle
  (admittance control, contact force, safety).

Neither imports the actor runtime: the device node that puts them in an actor
system is :class:`visurf.nodes.DeviceNode`.
"""

#: A namespace for the two driver packages: import ``visurf.drivers.canopen`` or
#: ``visurf.drivers.haptics`` by name (importing one must not import the other).
__all__: list[str] = []
