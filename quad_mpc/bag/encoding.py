"""A ROS-free CDR encoder for writing messages without rclpy (tests, benches, tools).

Not used by the bag writer or reader: they move serialized bytes.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any, Callable

from quad_mpc.bag.definitions import message_definition, split_type_name
from quad_sim.errors import ConfigError

__all__ = ["message_encoder"]


def message_encoder(type_name: str, search_paths: Sequence[str] | None = None,
                    definition: str | None = None) -> Callable[[Any], bytes]:
    """A ROS-free CDR serializer for a message type (``mcap_ros2``'s, from the definition).

    Parameters
    ----------
    type_name : str
        ``"pkg/msg/Type"``.
    search_paths : sequence of str, optional
        As for :func:`message_definition`.
    definition : str, optional
        Full definition text (default: :func:`message_definition`).

    Returns
    -------
    callable
        ``encode(message) -> bytes`` where ``message`` is a mapping (nested mappings for
        nested types; missing fields take their defaults) or an object with the fields as
        attributes. The bytes are what ``rclpy.serialization.serialize_message`` produces.
    """
    from mcap_ros2._dynamic import serialize_dynamic

    text = message_definition(type_name, search_paths) if definition is None else definition
    package, name = split_type_name(type_name)
    try:
        encoders = serialize_dynamic(type_name, text)
    except Exception as exc:  # noqa: BLE001 - the vendored parser raises various types
        raise ConfigError(f"cannot build a CDR encoder for {type_name}: {exc}") from exc
    encoder = encoders.get(type_name) or encoders.get(f"{package}/{name}")
    if encoder is None:
        raise ConfigError(f"definition text does not define {type_name}")

    def encode(message: Any) -> bytes:
        try:
            return encoder(_as_fields(message))
        except Exception as exc:  # noqa: BLE001 - wrong field types surface as various errors
            raise ConfigError(f"cannot serialize {type_name}: {type(exc).__name__}: {exc}"
                              ) from exc

    return encode


def _as_fields(value: Any) -> Any:
    """Mappings -> attribute objects (mcap_ros2 would read dict methods such as ``values``
    as fields), numpy arrays -> lists, recursively."""
    from types import SimpleNamespace

    if isinstance(value, Mapping):
        return SimpleNamespace(**{str(k): _as_fields(v) for k, v in value.items()})
    if isinstance(value, (list, tuple)):
        return [_as_fields(v) for v in value]
    if hasattr(value, "tolist") and hasattr(value, "ndim"):  # numpy array or scalar
        return value.tolist()
    return value
