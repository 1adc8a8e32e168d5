"""The simulated nodes' SDO server: canopen's, answering every request as a drive would.

canopen's ``SdoServer`` unpacks the command byte before its own error handling
(a 0-byte request raises ``struct.error`` in the thread that read it, the
master's cycle thread in lockstep), logs a traceback for a segment that comes
with no transfer open, and answers a bad length with a general error. A real
drive answers every request it can read with a response or an abort (CiA 301,
7.2.4.3.17) and is never stopped by one. :class:`SimSdoServer` does that:

===========================================  ==============================
request                                      answer
===========================================  ==============================
no data at all                               abort 0x05040001 (command specifier not valid)
1 to 7, or more than 8, data bytes           abort 0x06070010 (length does not match)
unknown command specifier, block download    abort 0x05040001
a segment with no transfer open              abort 0x05040001
object missing / not writable / bad length   canopen's abort (0x0602..., 0x0601..., 0x0607...)
anything else that fails inside the server   abort 0x08000000 (general error), logged
any request while the node is NMT STOPPED    nothing (CiA 301: no SDO in STOPPED)
===========================================  ==============================

Only expedited and segmented transfers are served (a block upload request is
answered as a segmented upload, which CiA 301 allows).
"""

from __future__ import annotations

import logging
import struct

import canopen
from canopen.sdo import SdoAbortedError, SdoServer
from canopen.sdo import constants as sdo

from .._frames import RateLimitedLog

logger = logging.getLogger(__name__)

ABORT_INVALID_COMMAND_SPECIFIER = sdo.ABORT_INVALID_COMMAND_SPECIFIER
ABORT_LENGTH_NOT_MATCHED = sdo.ABORT_LENGTH_NOT_MATCHED
ABORT_NOT_IN_OD = sdo.ABORT_NOT_IN_OD
ABORT_GENERAL_ERROR = sdo.ABORT_GENERAL_ERROR
#: Every SDO frame has 8 data bytes (CiA 301).
SDO_FRAME_BYTES = 8
_COMMAND_MASK = 0xE0


class SimSdoServer(SdoServer):
    """An :class:`canopen.sdo.SdoServer` that never raises and answers malformed
    requests with the abort a drive would send (see the module docstring).

    Args:
        node: the ``LocalNode`` it serves.
        node_id: its node id (gives the COB-IDs).
    """

    def __init__(self, node: canopen.LocalNode, node_id: int) -> None:
        super().__init__(0x600 + node_id, 0x580 + node_id, node)
        self.node_id = node_id
        self._index, self._subindex = 0, 0  # what an abort names before the first request
        self._transfer: str | None = None  # "upload" / "download" while segmented
        self._log = RateLimitedLog(logger)
        #: Fault injection: answer nothing (a hung SDO server; heartbeat and PDOs go on).
        self.muted = False

    def on_request(self, can_id: int, data: bytearray, timestamp: float) -> None:
        """Answer one request frame (from the network's dispatch; never raises).

        A node in NMT STOPPED answers nothing (CiA 301: only NMT and error control then).
        """
        if self.muted or self._node.nmt.state == "STOPPED":
            return
        if len(data) != SDO_FRAME_BYTES:
            self.abort_malformed(bytes(data))
            return
        command = data[0]
        ccs = command & _COMMAND_MASK
        try:
            self._serve(ccs, command, data)
        except SdoAbortedError as err:
            self._end(err.code)
        except KeyError:
            self._end(ABORT_NOT_IN_OD)
        except Exception as err:
            self._log.log(
                logging.WARNING,
                ("failed", ccs),
                "node %d: SDO request %s failed inside the server (%s: %s); aborted with a "
                "general error",
                self.node_id,
                bytes(data).hex(),
                type(err).__name__,
                err,
            )
            self._end(ABORT_GENERAL_ERROR)

    def abort_malformed(self, data: bytes) -> None:
        """Answer a request frame of the wrong length with an abort (never raises)."""
        self._index = int.from_bytes(data[1:3], "little") if len(data) >= 3 else 0
        self._subindex = data[3] if len(data) >= 4 else 0
        self._end(ABORT_INVALID_COMMAND_SPECIFIER if not data else ABORT_LENGTH_NOT_MATCHED)

    def _serve(self, ccs: int, command: int, data: bytearray) -> None:
        if ccs not in (sdo.REQUEST_SEGMENT_UPLOAD, sdo.REQUEST_SEGMENT_DOWNLOAD):
            # not a segment: bytes 1-3 are the object an answer or an abort names
            _, self._index, self._subindex = sdo.SDO_STRUCT.unpack_from(data)
        if ccs in (sdo.REQUEST_UPLOAD, sdo.REQUEST_BLOCK_UPLOAD):
            self._transfer = None
            self._buffer = None
            self.init_upload(data)
            if self._buffer is not None:
                self._transfer = "upload"
        elif ccs == sdo.REQUEST_SEGMENT_UPLOAD:
            if self._transfer != "upload":
                raise SdoAbortedError(ABORT_INVALID_COMMAND_SPECIFIER)
            self.segmented_upload(command)
            if not self._buffer:
                self._transfer = None
        elif ccs == sdo.REQUEST_DOWNLOAD:
            self._transfer = None
            self.init_download(data)
            if not command & sdo.EXPEDITED:
                self._transfer = "download"
        elif ccs == sdo.REQUEST_SEGMENT_DOWNLOAD:
            if self._transfer != "download":
                raise SdoAbortedError(ABORT_INVALID_COMMAND_SPECIFIER)
            try:
                self.segmented_download(command, data)
            finally:
                if command & sdo.NO_MORE_DATA:
                    self._transfer = None
        elif ccs == sdo.REQUEST_ABORTED:
            self._transfer = None
            self.last_received_error = struct.unpack_from("<L", data, 4)[0]
        else:  # block download, and the unused specifier 7
            raise SdoAbortedError(ABORT_INVALID_COMMAND_SPECIFIER)

    def _end(self, code: int) -> None:
        """Abort the transfer (if any) with ``code``."""
        self._transfer = None
        self._buffer = None
        try:
            self.abort(code)
        except Exception as err:  # the bus is closing
            logger.debug("node %d: cannot send an SDO abort: %s", self.node_id, err)
