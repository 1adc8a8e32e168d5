"""Device drivers at the edge of ViSurf.

- :mod:`visurf.drivers.canopen`: the CANopen master for the 6-DOF haptic rig and
  the simulated rig that speaks real CANopen on a virtual bus.
"""
