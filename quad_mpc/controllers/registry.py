"""Controllers by name: the entry-point group ``quad_mpc.controllers``.

A package registers a controller class (a :class:`~quad_mpc.controllers.base.Controller`
subclass) under a name in its packaging metadata, e.g. in ``pyproject.toml``::

    [project.entry-points."quad_mpc.controllers"]
    my_pid = "my_package.controller:MyPid"

and ``mpc_node --ros-args -p controller:=my_pid`` (or ``controller: {name: my_pid}`` in a
scenario) flies it. This package registers ``mpc``, ``pid`` and ``lqr`` the same way
(``setup.py``).
"""

from __future__ import annotations

import re
from importlib.metadata import EntryPoint, entry_points
from typing import Any

from quad_mpc.controllers.base import Controller
from quad_sim.errors import ConfigError

#: The entry-point group controllers register under.
GROUP = "quad_mpc.controllers"
#: The default controller.
DEFAULT = "mpc"
#: A name is a ROS parameter prefix and a Python identifier.
NAME_PATTERN = re.compile(r"^[a-z][a-z0-9_]*$")


class UnknownControllerError(ConfigError):
    """No controller of that name is installed."""


class ControllerLoadError(ConfigError):
    """The controller's entry point failed to import or is not a Controller class."""


def installed() -> dict[str, EntryPoint]:
    """{name: entry point} of every installed controller, sorted by name."""
    found = {ep.name: ep for ep in entry_points(group=GROUP)}
    return dict(sorted(found.items()))


def load(name: Any) -> type[Controller]:
    """The controller class registered as ``name``.

    Raises
    ------
    UnknownControllerError
        ``name`` is not installed (the message lists the installed names).
    ControllerLoadError
        Its module failed to import, or the object is not a Controller subclass.
    """
    available = installed()
    if not isinstance(name, str) or name not in available:
        names = ", ".join(available) or "none"
        raise UnknownControllerError(f"unknown controller {name!r}; installed (entry-point "
                                     f"group {GROUP}): {names}")
    ep = available[name]
    try:
        cls = ep.load()
    except Exception as exc:   # a plugin's import may fail in any way: one line
        raise ControllerLoadError(f"controller {name!r} ({ep.value}) failed to load: "
                                  f"{type(exc).__name__}: {exc}") from None
    if not (isinstance(cls, type) and issubclass(cls, Controller)):
        raise ControllerLoadError(f"controller {name!r} ({ep.value}) is not a subclass of "
                                  "quad_mpc.controllers.Controller")
    if not NAME_PATTERN.match(name):
        raise ControllerLoadError(f"controller name {name!r} must match "
                                  f"{NAME_PATTERN.pattern} (it is a ROS parameter prefix)")
    return cls


def make(name: str, vehicle: Any, Ts: float, settings: Any = None,
         **context: Any) -> Controller:
    """Build the controller ``name`` (see :class:`~quad_mpc.controllers.base.Controller` for
    the arguments).

    Raises
    ------
    ConfigError
        Unknown name, failed load, or settings the controller refuses.

    Examples
    --------
    >>> from quad_sim.params import VehicleParams
    >>> c = make("pid", VehicleParams(), 0.02)
    >>> c.update(0.0, [0.0] * 6, None).result.u.round(3).tolist()
    [4.905, 0.0, 0.0, 0.0]
    """
    cls = load(name)
    try:
        return cls(vehicle, Ts, settings, **context)
    except ConfigError:
        raise
    except Exception as exc:   # a plugin's constructor may fail in any way: one line
        raise ControllerLoadError(f"controller {name!r} failed to build: "
                                  f"{type(exc).__name__}: {exc}") from None


__all__ = ["ControllerLoadError", "DEFAULT", "GROUP", "UnknownControllerError", "installed",
           "load", "make"]
