"""The one exception tree of ViSurf.

Every error ViSurf raises on purpose derives from :class:`VisurfError`, so a
caller can catch the whole family with one clause. Bad values are also
``ValueError`` (and bad types ``TypeError``) so ordinary Python code that
expects those keeps working::

    VisurfError
    ├── GeometryError
    │   ├── InvalidFormError          (ValueError)  bad knots, degree, weights, points
    │   ├── ParameterDomainError      (ValueError)  a parameter outside the domain
    │   ├── FormatError               (ValueError)  a malformed or future-version file
    │   └── InvalidQueryError         (ValueError)  a bad query point, segment or ray
    ├── DeformationError              (ValueError)  a deformation that cannot be applied
    ├── ConfigError                   (ValueError)  launch / rig / EDS file rejected
    │   ├── ToolSpecError             (also DeformationError) unknown tool kind / bad tool param
    │   └── BusLoadError              (also DeviceError) the PDO configuration overloads the bus
    ├── ActorError
    │   ├── AskTimeoutError           (TimeoutError) an ask got no reply in time
    │   ├── ActorStoppedError                        message to a stopped actor
    │   ├── MailboxFullError                         bounded mailbox rejected a message
    │   └── ProcessError                             a process of a launch failed or died
    │                                                (``kind``: the error it reported)
    ├── RecordingError                (ValueError)  unreadable or truncated recording
    ├── WireError                     (ValueError)  a message from a peer refused: unknown
    │                                               type, other schema version, bad fields
    ├── ExportError                   (ValueError)  unknown export format, unwritable path
    ├── DisplayError                                   no usable vispy / OpenGL backend (viz)
    ├── UsageError                    (ValueError)  command-line options that cannot be honoured
    ├── ExperimentError                              a sweep that cannot run: no cluster, other
    │                                               versions on its workers
    ├── OutputError                                  an output could not be written mid-job (disk full)
    └── DeviceError                                  ``code``: the device's error code, if any
        ├── CanBusError                              python-can / canopen failures, wrapped
        │   └── BusConflictError                     frames another master sent (SYNC, NMT, RPDO)
        ├── NodeTimeoutError          (TimeoutError) SDO / NMT / state machine waits
        ├── DriveFaultError                          a CiA 402 drive reported a fault
        │                                            (``code``: its last EMCY code)
        ├── EmergencyError                           an EMCY frame arrived (``code``,
        │                                            ``register``, ``node``)
        ├── HeartbeatLostError                       a node fell silent
        ├── NodeResetError                           a node reset itself (its boot-up was seen)
        ├── BusLoadError              (also ConfigError, above)
        └── SafetyStopError                          the haptic loop went to quick stop

Foreign exceptions are wrapped with ``raise ... from err`` so the cause stays
visible. A device error keeps the device's own error code (``EmergencyError(
"...", code=0x2310)``); its readable name is canopen's
(:class:`canopen.emcy.EmcyError`), shown in the message.
"""

from __future__ import annotations


class VisurfError(Exception):
    """Base of every error ViSurf raises on purpose."""


class GeometryError(VisurfError):
    """A B-spline form or a geometric query was invalid."""


class InvalidFormError(GeometryError, ValueError):
    """A form's definition breaks a rule (knots, degree, weights, points)."""


class ParameterDomainError(GeometryError, ValueError):
    """A parameter lies outside the form's parameter domain."""


class FormatError(GeometryError, ValueError):
    """A serialized file is malformed, or of a version this ViSurf cannot read."""


class DeformationError(VisurfError, ValueError):
    """A deformation request cannot be applied; the form is left unchanged."""


class ConfigError(VisurfError, ValueError):
    """A configuration file (launch, rig, EDS) was rejected."""


class ActorError(VisurfError):
    """An actor-runtime failure."""


class AskTimeoutError(ActorError, TimeoutError):
    """An ask got no reply within its timeout."""


class ActorStoppedError(ActorError):
    """A message was sent to an actor that has stopped."""


class MailboxFullError(ActorError):
    """A bounded mailbox refused a message under the ``reject`` overflow policy."""


class ProcessError(ActorError):
    """A process of a launch failed (its error, by type name and message) or died.

    Attributes:
        kind: the type name of the error the process reported ("" if it died).
    """

    def __init__(self, message: str, kind: str = "") -> None:
        super().__init__(message)
        self.kind = kind


class RecordingError(VisurfError, ValueError):
    """A recording could not be read or written."""


class WireError(VisurfError, ValueError):
    """A message from another process was refused: not a ViSurf envelope, an
    unknown type, another schema version, or fields that do not fit its type."""


class DeviceError(VisurfError):
    """A failure on the device side (CAN bus, drives, sensor, haptic loop).

    Args:
        message: what happened and what to do.
        code: the device's error code (an EMCY code), or None.

    Attributes:
        code: the device's error code, or None.
    """

    def __init__(self, message: str = "", *, code: int | None = None) -> None:
        super().__init__(message)
        self.code = code


class CanBusError(DeviceError):
    """python-can or canopen failed; the original error is the ``__cause__``."""


class BusConflictError(CanBusError):
    """Another producer is on the bus: SYNC, NMT or RPDO frames this master did not send."""


class NodeTimeoutError(DeviceError, TimeoutError):
    """A CANopen node did not answer (SDO, NMT, CiA 402 transition) in time."""


class DriveFaultError(DeviceError):
    """A CiA 402 drive is in FAULT."""


class EmergencyError(DeviceError):
    """A node sent an EMCY frame.

    Attributes:
        code: the EMCY error code.
        register: the error register (object 0x1001), or None.
        node: the sending node's rig-file name ("" when unknown).
    """

    def __init__(
        self,
        message: str = "",
        *,
        code: int | None = None,
        register: int | None = None,
        node: str = "",
    ) -> None:
        super().__init__(message, code=code)
        self.register = register
        self.node = node


class HeartbeatLostError(DeviceError):
    """A node's heartbeat stopped arriving within its consumer time."""


class NodeResetError(DeviceError):
    """A node reset itself while the rig ran: its boot-up was on the bus, its
    configuration (PDOs, mode, ``sdo`` list) is gone until the master re-configures it."""


class BusLoadError(ConfigError, DeviceError):
    """The configured PDO traffic exceeds the allowed bus-load ceiling (refused when the
    rig file is loaded, so it is a :class:`ConfigError`; and a :class:`DeviceError` as
    what the device cannot do)."""


class SafetyStopError(DeviceError):
    """The haptic loop stopped the drives (quick stop) for a safety reason."""


class InvalidQueryError(GeometryError, ValueError):
    """A geometric query (projection point, segment, ray) is malformed."""


class ExportError(VisurfError, ValueError):
    """A form could not be exported: unknown format, a form that format cannot
    hold, a missing optional package, or a path that cannot be written (the
    ``OSError`` is the ``__cause__``). No file is left half-written."""


class ToolSpecError(ConfigError, DeformationError):
    """A tool spec names an unknown tool kind or a bad parameter (key named).

    Both a :class:`ConfigError` (it comes from a config or process file) and a
    :class:`DeformationError` (the deformation it asks for cannot be applied).
    """


class DisplayError(VisurfError):
    """No usable vispy / OpenGL backend (headless EGL or a desktop window)."""


class OutputError(VisurfError):
    """Writing an output failed while the job ran (disk full, an I/O error): not the
    user's path, which was checked before the job started. ``visurf`` exits 1.
    Nothing is left half-written; the ``OSError`` is the ``__cause__``."""


class UsageError(VisurfError, ValueError):
    """A command-line request that cannot be carried out as asked (options that
    contradict each other, an output the command cannot write, a window with no
    display). ``visurf`` prints it as one line and exits 2."""


class ExperimentError(VisurfError):
    """A parameter sweep cannot run: the cluster is unreachable, has no workers, or its
    workers run another ViSurf (or none)."""
