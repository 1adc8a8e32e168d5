"""A view model fed message by message and encoded at a bounded rate: what a live view
and a recording share.

The rate is counted on the messages' own clock (``t_s``, seconds): a change
arriving within a period of the last frame is held back (latest state wins)
and goes out with the next frame, or with :meth:`SceneStream.flush`.
"""

from __future__ import annotations

import logging
import time
from typing import Any

from visurf.drawing import ToolSelections, ViewModel
from visurf.foxglove._scene import FoxgloveMessage, SceneEncoder
from visurf.typing import ToolSpecLike

logger = logging.getLogger(__name__)

#: The fastest the scene is sent or recorded (a person sees no more; a browser draws no more).
MAX_RATE_HZ = 30.0


class SceneStream:
    """Messages in, Foxglove frames out, at most ``rate_hz`` per second of message time.

    Args:
        rate_hz: most frames per second, in (0, 30].
        hardness_n: the hardness the HUD shows, newtons.
        tool_spec: the tool shown before a deform request names one.
        encoder: the encoder (a default :class:`SceneEncoder` when None).

    Attributes:
        frames: frames encoded.
        encode_s: time spent encoding them, seconds.
        bytes: payload bytes encoded.

    Raises:
        ValueError: for a rate outside (0, 30].
        ConfigError: without the SDK.
    """

    def __init__(
        self,
        rate_hz: float = MAX_RATE_HZ,
        *,
        hardness_n: float | None = None,
        tool_spec: ToolSpecLike | None = None,
        encoder: SceneEncoder | None = None,
    ) -> None:
        if isinstance(rate_hz, bool) or not 0.0 < rate_hz <= MAX_RATE_HZ:
            raise ValueError(f"rate_hz must be in (0, {MAX_RATE_HZ:g}], got {rate_hz!r}")
        self.period_s = 1.0 / float(rate_hz)
        self.model = ViewModel(hardness_n=hardness_n, tool_spec=tool_spec)
        self.encoder = encoder if encoder is not None else SceneEncoder()
        self._selections = ToolSelections()
        self._last_s = -float("inf")
        self._bad_types: set[str] = set()
        self.pending = False
        self.frames = 0
        self.encode_s = 0.0
        self.bytes = 0

    @property
    def due_s(self) -> float:
        """When the next frame may go out, seconds of message time."""
        return self._last_s + self.period_s

    def take(self, message: Any, t_s: float) -> list[FoxgloveMessage]:
        """Take one message at ``t_s``; returns a frame when one is due, else ``[]``.

        A message the view cannot show (a FormState of something that is no
        form) is logged once per type and left out.
        """
        try:
            select = self._selections.before(message)
            if select is not None:
                self.model.consume(select)
            changed = self.model.consume(message)
        except TypeError as err:
            name = type(message).__name__
            if name not in self._bad_types:
                self._bad_types.add(name)
                logger.warning("Foxglove view: a %s left out: %s", name, err)
            return []
        if not changed:
            return []
        self.pending = True
        return self.frame(t_s) if t_s >= self.due_s else []

    def flush(self, t_s: float) -> list[FoxgloveMessage]:
        """The frame of the changes held back, if any."""
        return self.frame(t_s) if self.pending else []

    def frame(self, t_s: float, *, full: bool = False) -> list[FoxgloveMessage]:
        """Encode now what changed (everything with ``full``)."""
        t0 = time.perf_counter()
        out = self.encoder.frame(self.model, t_s, full=full)
        self.encode_s += time.perf_counter() - t0
        self.frames += 1
        self.bytes += sum(len(m.payload) for m in out)
        self._last_s = t_s
        self.pending = False
        return out
