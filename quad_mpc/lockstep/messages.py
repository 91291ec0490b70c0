"""The two handshake messages of the lockstep protocol and their one JSON form.

The simulator *announces* its run on ``run_config`` (std_msgs/String, latched), a controller
*confirms* it on ``controller_ready`` (std_msgs/String, latched). Both are JSON objects; this
module is the only place that knows their keys (docs/protocol.md specifies them).

Example
-------
>>> a = Announcement(control_period=0.02, output_period=0.001, mode="lockstep",
...                  vehicle={"mass": 1.0}, mismatch={}, duration=1.0, run_token=7,
...                  control_readers=1)
>>> Announcement.from_json(a.to_json()) == a
True
>>> Confirmation.from_json(Confirmation("/mpc_node", 0.02, 7).to_json()).run_token
7
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field, fields
from typing import Any, ClassVar

__all__ = ["PROTOCOL_VERSION", "Announcement", "Confirmation", "ProtocolError",
           "VersionMismatch", "announced_token", "period_ns"]

#: The protocol this package speaks. Both sides must speak the same one (docs/protocol.md,
#: "Version rule"); a change of any key, meaning or rule increments it.
PROTOCOL_VERSION = 1


class ProtocolError(ValueError):
    """A handshake message that is not what the protocol allows (the message says why)."""


class VersionMismatch(ProtocolError):
    """The other side speaks another protocol version.

    Attributes
    ----------
    theirs, ours : int or None
        The versions (None: the message carries none).
    run_token : int or None
        The run the message is about, if it could be read (a side ignores a mismatch of
        another run's message).
    """

    def __init__(self, what: str, theirs: Any, ours: int, run_token: int | None) -> None:
        self.theirs, self.ours, self.run_token = theirs, ours, run_token
        said = "no protocol_version" if theirs is None else f"protocol version {theirs}"
        super().__init__(f"lockstep protocol version mismatch: the {what} has {said}, this "
                         f"side speaks version {ours} (run both sides from releases that "
                         "speak the same version)")


def period_ns(seconds: float) -> int:
    """A period [s] on the protocol's integer-nanosecond grid (how both sides compare them)."""
    return int(round(float(seconds) * 1e9))


def _decode(cls, text: str | bytes, what: str):
    """``cls`` from its JSON text: one clear :class:`ProtocolError` for anything else."""
    try:
        data = json.loads(text)
    except (ValueError, TypeError) as exc:
        raise ProtocolError(f"{what} is not JSON: {exc}") from None
    if not isinstance(data, dict):
        raise ProtocolError(f"{what} must be a JSON object, got {type(data).__name__}")
    token = data.get("run_token")
    token = token if isinstance(token, int) and not isinstance(token, bool) else None
    if data.get("protocol_version") != PROTOCOL_VERSION:
        raise VersionMismatch(what, data.get("protocol_version"), PROTOCOL_VERSION, token)
    values = {}
    for f in fields(cls):
        if f.name not in data:
            if f.name in cls.OPTIONAL:
                continue
            raise ProtocolError(f"{what} lacks the key {f.name!r} (keys: "
                                f"{', '.join(x.name for x in fields(cls))})")
        kind = cls.TYPES[f.name]
        value = data[f.name]
        try:
            if kind is int and (isinstance(value, bool) or not isinstance(value, int)):
                raise TypeError(f"an integer, got {value!r}")
            if kind is float and (isinstance(value, bool)
                                  or not isinstance(value, (int, float))):
                raise TypeError(f"a number, got {value!r}")
            if kind in (str, dict) and not isinstance(value, kind):
                raise TypeError(f"a {'string' if kind is str else 'JSON object'}, got "
                                f"{value!r}")
        except TypeError as exc:
            raise ProtocolError(f"{what}: {f.name!r} must be {exc}") from None
        values[f.name] = kind(value)
    if not 0 <= values["run_token"] < 2 ** 64:
        raise ProtocolError(f"{what}: run_token must be a uint64, got {values['run_token']}")
    return cls(**values)


@dataclass(frozen=True)
class Announcement:
    """The simulator's run configuration, what a controller must agree with.

    Attributes
    ----------
    control_period : float
        Ts [s]: measurements come at t_k = k Ts, one control answers each.
    output_period : float
        The state grid [s] (``state`` topic).
    mode : str
        ``"lockstep"`` (the simulator waits for each control) or ``"realtime"``.
    vehicle : dict
        The nominal vehicle parameters (quad_sim.params.VehicleParams names and SI units).
    mismatch : dict
        Deliberate plant scalings that differ from 1 (the true vehicle differs by these).
    duration : float
        Simulated length of the run [s] (0: until stopped).
    run_token : int
        The run's random uint64 token (never 0); every message of the run carries it.
    control_readers : int
        Readers the controller's control publisher must be matched with before it confirms
        (0: no requirement).
    protocol_version : int
        :data:`PROTOCOL_VERSION` of the simulator.
    """

    control_period: float
    output_period: float
    mode: str
    vehicle: dict = field(default_factory=dict)
    mismatch: dict = field(default_factory=dict)
    duration: float = 0.0
    run_token: int = 0
    control_readers: int = 0
    protocol_version: int = PROTOCOL_VERSION

    TYPES: ClassVar[dict] = {"control_period": float, "output_period": float, "mode": str,
                             "vehicle": dict, "mismatch": dict, "duration": float,
                             "run_token": int, "control_readers": int, "protocol_version": int}
    OPTIONAL: ClassVar[tuple] = ("mismatch", "duration", "control_readers")

    def to_json(self) -> str:
        """The one JSON form (the ``data`` of the std_msgs/String on ``run_config``)."""
        return json.dumps(asdict(self))

    @classmethod
    def from_json(cls, text: str | bytes) -> "Announcement":
        """Parse an announcement.

        Raises
        ------
        VersionMismatch
            Another (or no) ``protocol_version``.
        ProtocolError
            Not JSON, a key missing or of the wrong type.
        """
        return _decode(cls, text, "run announcement")

    @property
    def control_period_ns(self) -> int:
        return period_ns(self.control_period)


@dataclass(frozen=True)
class Confirmation:
    """A controller's agreement to run the announced configuration.

    Attributes
    ----------
    node : str
        The controller's fully qualified node name (the simulator watches it on the graph).
    control_period : float
        The controller's Ts [s]; must equal the announcement's (on the ns grid).
    run_token : int
        The announced token, confirmed.
    protocol_version : int
        :data:`PROTOCOL_VERSION` of the controller.
    """

    node: str
    control_period: float
    run_token: int
    protocol_version: int = PROTOCOL_VERSION

    TYPES: ClassVar[dict] = {"node": str, "control_period": float, "run_token": int,
                             "protocol_version": int}
    OPTIONAL: ClassVar[tuple] = ()

    def to_json(self) -> str:
        """The one JSON form (the ``data`` of the std_msgs/String on ``controller_ready``)."""
        return json.dumps(asdict(self))

    @classmethod
    def from_json(cls, text: str | bytes) -> "Confirmation":
        """Parse a confirmation (raises as :meth:`Announcement.from_json`)."""
        return _decode(cls, text, "controller confirmation")


def announced_token(text: str | bytes) -> int | None:
    """The run token an announcement carries, whatever its version (None if unreadable): what
    a recorder files a run's messages under."""
    try:
        return Announcement.from_json(text).run_token
    except VersionMismatch as exc:
        return exc.run_token
    except ProtocolError:
        return None
