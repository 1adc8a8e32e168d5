"""ViSurf: a virtual surface modeler for direct and regional free-form manipulation.

Packages, from the pure core outward (a package imports only those above it
in this list; ``tests/test_layers.py`` checks it):

- :mod:`visurf.errors`, :mod:`visurf.messages`, :mod:`visurf.names`,
  :mod:`visurf.typing`: the exception tree, the typed messages, every topic,
  service and parameter name, and the shared type aliases.
- :mod:`visurf.forms`: non-uniform B-spline curves and surfaces (pure geometry).
- :mod:`visurf.tools`: DDM / RDDM deformations and the tool library (pure);
  :mod:`visurf.exports`: CAD and mesh files.
- :mod:`visurf.actors`: the asyncio actor runtime (actors, system, topics,
  services, parameters, clocks, introspection).
- :mod:`visurf.drivers`: the CANopen master, the simulated rig, the haptic loop.
- :mod:`visurf.nodes`: the form, tool, scripted and device actors.
- :mod:`visurf.recording`: MCAP recordings and replay; :mod:`visurf.launch`:
  launch files and the runner that composes the nodes.
- :mod:`visurf.viz`: vispy visualization (consumes messages only).
- :mod:`visurf.experiments`: parameter sweeps of deformations on Dask.
- :mod:`visurf.cli`: the ``visurf`` command.
"""

__version__ = "0.1.0"
