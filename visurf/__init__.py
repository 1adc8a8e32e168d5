"""ViSurf: a virtual surface modeler for direct and regional free-form manipulation.

Sub-packages, from the pure core outward:

- :mod:`visurf.forms`: non-uniform B-spline curves and surfaces (pure geometry).
- :mod:`visurf.tools`: DDM / RDDM deformations and the tool library (pure).
- :mod:`visurf.actors`: the asyncio actor runtime, form and tool actors.
- :mod:`visurf.drivers`: the CANopen master and the simulated rig.
- :mod:`visurf.viz`: vispy visualization (consumes messages only).
"""

__version__ = "0.1.0"
