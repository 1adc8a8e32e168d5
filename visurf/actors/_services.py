"""Services (request/response, served by an actor) and typed parameters.

A service (a :class:`visurf.names.Service`: a name and its request class) is
an endpoint served by one actor: :meth:`Services.call` checks the request
type and asks the actor, so a service call inherits the actor's ordering,
timeout and stopped-actor semantics.

Parameters are named, typed values (``/trowel/stiffness_n_per_m``) that
actors read when they need them and that a launch file or a user can change
while the system runs; a change is validated before it is applied. Actors
declare them with a :class:`visurf.names.Param` (name, type, meaning, lower
bound); a launch file presets them by name.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Awaitable, Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, TypeVar, overload

from visurf.errors import ActorError
from visurf.names import Param, Service

if TYPE_CHECKING:
    from visurf.actors._actor import Actor

logger = logging.getLogger(__name__)

T = TypeVar("T")

#: Calls a service served in another process: ``(service, request, timeout_s) -> response``.
RemoteCaller = Callable[[Service[Any], Any, float], Awaitable[Any]]


@dataclass(frozen=True, slots=True)
class _Service:
    name: str
    request_type: type
    actor: Actor


class Services:
    """The service registry of one system."""

    def __init__(self) -> None:
        self._services: dict[str, _Service] = {}
        self._remote: RemoteCaller | None = None

    def set_remote(self, caller: RemoteCaller | None) -> None:
        """Route calls of services not served here to ``caller`` (a transport to other
        processes), or stop doing so (None)."""
        self._remote = caller

    def advertise(self, service: Service[Any], actor: Actor) -> None:
        """Serve ``service`` by asking ``actor`` with its requests.

        Raises:
            ValueError: if the service is already served.
            TypeError: if ``service`` is not a :class:`~visurf.names.Service`.
        """
        if not isinstance(service, Service):
            raise TypeError(f"services are visurf.names.Service objects, not {service!r}")
        name = service.name
        if name in self._services:
            raise ValueError(
                f"service {name!r} is already served by {self._services[name].actor.name!r}"
            )
        self._services[name] = _Service(name, service.request_type, actor)

    def withdraw(self, service: Service[Any]) -> None:
        """Stop serving ``service`` (no error if it is not served)."""
        self._services.pop(service.name, None)

    def served(self, service: Service[Any]) -> bool:
        """Whether ``service`` is served."""
        return service.name in self._services

    def names(self) -> list[str]:
        """Served service names, sorted."""
        return sorted(self._services)

    def server(self, name: str) -> str:
        """The name of the actor serving ``name``."""
        return self._lookup(name).actor.name

    def _lookup(self, name: str) -> _Service:
        try:
            return self._services[name]
        except KeyError:
            raise ActorError(
                f"no service {name!r}; served: {', '.join(self.names()) or 'none'}"
            ) from None

    async def call(self, service: Service[T], request: T, timeout_s: float = 1.0) -> Any:
        """Call ``service`` and return its response.

        A service served in another process is called through the remote caller
        (:meth:`set_remote`), with the same timeout.

        Raises:
            ActorError: if no such service is served (here or, with a remote
                caller, anywhere).
            TypeError: if ``request`` is not of the service's request class.
            AskTimeoutError, ActorStoppedError: as :meth:`Actor.ask`.
        """
        if service.name not in self._services and self._remote is not None:
            if not isinstance(request, service.request_type):
                raise TypeError(
                    f"service {service.name!r} takes {service.request_type.__name__}, "
                    f"got {type(request).__name__}"
                )
            return await self._remote(service, request, timeout_s)
        svc = self._lookup(service.name)
        if not isinstance(request, svc.request_type):
            raise TypeError(
                f"service {svc.name!r} takes {svc.request_type.__name__}, "
                f"got {type(request).__name__}"
            )
        return await svc.actor.ask(request, timeout_s=timeout_s)


@dataclass(slots=True)
class Parameter:
    """One declared parameter.

    Attributes:
        name: its name, ``/``-rooted (``/trowel/stiffness_n_per_m``).
        value: the current value.
        value_type: the type every value must have (int is accepted for float).
        description: what it means, with its unit.
        minimum: smallest allowed value for numbers (inclusive), or ``None``.
    """

    name: str
    value: Any
    value_type: type
    description: str = ""
    minimum: float | None = None


class Parameters:
    """The parameter store of one system."""

    def __init__(self) -> None:
        self._params: dict[str, Parameter] = {}
        self._listeners: dict[str, list[Callable[[str, Any], None]]] = {}

    @overload
    def declare(self, name: Param[T], default: T) -> T: ...

    @overload
    def declare(
        self, name: str, default: Any, description: str = "", minimum: float | None = None
    ) -> Any: ...

    def declare(
        self,
        name: Param[Any] | str,
        default: Any,
        description: str = "",
        minimum: float | None = None,
    ) -> Any:
        """Declare a parameter with a default; returns the current value.

        Args:
            name: a :class:`~visurf.names.Param` (which brings its meaning and
                lower bound) or a plain ``/``-rooted name.
            default: the value unless one was preset.
            description: what it means, with its unit (plain names only).
            minimum: the smallest allowed value (plain names only).

        Declaring again keeps an earlier value (a launch file may have set it
        first) as long as its type fits.

        Raises:
            ValueError: if the name is not ``/``-rooted or the default is out of range.
            TypeError: if an earlier value has another type.
        """
        if isinstance(name, Param):
            description, minimum = name.description, name.minimum
            name = name.name
        if not isinstance(name, str) or not name.startswith("/"):
            raise ValueError(f"parameter names start with '/', got {name!r}")
        value_type = (
            float
            if isinstance(default, int | float) and not isinstance(default, bool)
            else type(default)
        )
        existing = self._params.get(name)
        value = default if existing is None else existing.value
        param = Parameter(name, default, value_type, description, minimum)
        param.value = self._check(param, value)
        self._params[name] = param
        return param.value

    def preset(self, name: Param[Any] | str, value: Any) -> None:
        """Set a value before (or without) a declaration, as a launch file does."""
        if isinstance(name, Param):
            name = name.name
        existing = self._params.get(name)
        if existing is not None:
            self.set(name, value)
            return
        if not isinstance(name, str) or not name.startswith("/"):
            raise ValueError(f"parameter names start with '/', got {name!r}")
        self._params[name] = Parameter(name, value, type(value))

    @staticmethod
    def _check(param: Parameter, value: Any) -> Any:
        if param.value_type is float:
            if isinstance(value, bool) or not isinstance(value, int | float):
                raise TypeError(
                    f"parameter {param.name!r} takes a number, got {type(value).__name__}"
                )
            value = float(value)
            if not math.isfinite(value):
                raise ValueError(f"parameter {param.name!r} must be finite, got {value}")
        elif not isinstance(value, param.value_type):
            raise TypeError(
                f"parameter {param.name!r} takes {param.value_type.__name__}, "
                f"got {type(value).__name__}"
            )
        if param.minimum is not None and value < param.minimum:
            raise ValueError(f"parameter {param.name!r} must be >= {param.minimum}, got {value}")
        return value

    @overload
    def get(self, name: Param[T]) -> T: ...

    @overload
    def get(self, name: str) -> Any: ...

    def get(self, name: Param[Any] | str) -> Any:
        """The value of ``name`` (a :class:`~visurf.names.Param` or its name).

        Raises:
            KeyError: if not declared, naming the declared ones.
        """
        if isinstance(name, Param):
            name = name.name
        try:
            return self._params[name].value
        except KeyError:
            raise KeyError(
                f"no parameter {name!r}; declared: {', '.join(sorted(self._params)) or 'none'}"
            ) from None

    def set(self, name: Param[Any] | str, value: Any) -> None:
        """Change ``name`` after validating the value, then tell the listeners.

        Raises:
            KeyError: if not declared.
            TypeError, ValueError: if the value has the wrong type or range
                (the old value stays).
        """
        if isinstance(name, Param):
            name = name.name
        if name not in self._params:
            self.get(name)
        param = self._params[name]
        param.value = self._check(param, value)
        for listener in self._listeners.get(name, ()):
            listener(name, param.value)

    def on_change(self, name: Param[Any] | str, listener: Callable[[str, Any], None]) -> None:
        """Call ``listener(name, value)`` after every change of ``name``."""
        if isinstance(name, Param):
            name = name.name
        self._listeners.setdefault(name, []).append(listener)

    def items(self) -> list[Parameter]:
        """Every parameter, sorted by name."""
        return [self._params[k] for k in sorted(self._params)]
