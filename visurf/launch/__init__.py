"""Launch files: their schema, and the runner that composes the nodes and runs them.

* :func:`load_launch` / :func:`parse_launch`: read and validate a launch file
  (TOML or YAML) into a :class:`LaunchSpec`; a bad file gets one line naming
  the file, the key and the reason.
* :func:`run_launch`: build the nodes, wire the topics, run until done and
  shut down cleanly (:class:`LaunchResult`); :func:`make_form` builds a form
  node's initial form. A launch whose nodes name several processes runs one
  supervised child per process (:class:`ProcessOutcome` each);
  :func:`run_process` is one such process (``visurf node CONFIG --process
  NAME``), :func:`process_endpoints` where it listens and connects.

See ``configs/launch/*.toml`` for examples.
"""

from visurf.launch._process import process_endpoints, run_process
from visurf.launch._run import (
    FOXGLOVE_NODE,
    LaunchResult,
    ProcessOutcome,
    foxglove_endpoint,
    make_device_node,
    make_form,
    make_view_node,
    run_launch,
)
from visurf.launch._spec import (
    DeviceSpec,
    FormSpec,
    LaunchSpec,
    ProcessSpec,
    RecordSpec,
    ScriptedSpec,
    SystemSpec,
    ToolNodeSpec,
    ViewerSpec,
    load_launch,
    parse_launch,
    read_launch_data,
)

__all__ = [
    "FOXGLOVE_NODE",
    "DeviceSpec",
    "FormSpec",
    "LaunchResult",
    "LaunchSpec",
    "ProcessOutcome",
    "ProcessSpec",
    "RecordSpec",
    "ScriptedSpec",
    "SystemSpec",
    "ToolNodeSpec",
    "ViewerSpec",
    "foxglove_endpoint",
    "load_launch",
    "make_device_node",
    "make_form",
    "make_view_node",
    "parse_launch",
    "process_endpoints",
    "read_launch_data",
    "run_launch",
    "run_process",
]
