"""ROS 2 message interfaces without a ROS runtime: definitions, type hashes, classes.

:func:`message_definition` builds the concatenated ``ros2msg`` text rosbag2 stores in MCAP
schemas, :func:`type_description_hash` reads the RIHS01 hash rosidl generated, and
:func:`message_class` imports a type's generated Python class.
"""

from __future__ import annotations

import importlib
import os
import re
import sys
import threading
from collections.abc import Sequence
from pathlib import Path

from quad_sim.errors import ConfigError

__all__ = ["DEFINITION_SEPARATOR", "message_class", "message_definition", "split_type_name",
           "type_description_hash"]

#: Separator between the definitions of a concatenated ros2msg schema (80 '=' characters).
DEFINITION_SEPARATOR = "=" * 80 + "\n"

# Same grammar rosbag2's LocalMessageDefinitionSource uses (Jazzy): a type name is
# "pkg/Type" or "pkg/msg/Type"; a field type is the first word of a line, with an optional
# array suffix, followed by whitespace. Comment lines start with '#' and never match.
_TYPE_NAME_RE = re.compile(r"^([a-zA-Z0-9_]+)/(?:msg/)?([a-zA-Z0-9_]+)$")
_FIELD_TYPE_RE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_HEADER_FIELD_RE = re.compile(r"(^|\n)([ \t]*)Header(\[[^\]]*\])?([ \t]+)")
_PRIMITIVE_TYPES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string", "wstring",
})
_MAX_DEFINITION_DEPTH = 50

_definition_cache: dict[tuple[str, tuple[str, ...]], str] = {}
_spec_cache: dict[tuple[str, tuple[str, ...]], tuple[str, tuple[str, ...]]] = {}
_cache_lock = threading.Lock()


def _search_prefixes(search_paths: Sequence[str] | None) -> tuple[str, ...]:
    if search_paths is not None:
        if isinstance(search_paths, (str, bytes, os.PathLike)):
            search_paths = [os.fsdecode(search_paths)]
        return tuple(os.fspath(p) for p in search_paths)
    env = os.environ.get("AMENT_PREFIX_PATH", "")
    prefixes = [p for p in env.split(os.pathsep) if p]
    # Without a sourced ROS environment (e.g. ROS 2 from PyPI in a venv) the interface
    # packages live in the interpreter's prefix.
    if sys.prefix not in prefixes:
        prefixes.append(sys.prefix)
    return tuple(prefixes)


def split_type_name(type_name: str) -> tuple[str, str]:
    match = _TYPE_NAME_RE.match(type_name)
    if match is None:
        raise ConfigError(f"message type name {type_name!r} is not of the form 'pkg/msg/Type' "
                          "or 'pkg/Type'")
    return match.group(1), match.group(2)


def _find_interface_file(package: str, name: str, suffix: str,
                         prefixes: tuple[str, ...]) -> Path | None:
    for prefix in prefixes:
        for candidate in (Path(prefix, "share", package, "msg", name + suffix),
                          Path(prefix, package, "msg", name + suffix)):
            if candidate.is_file():
                return candidate
    return None


def _load_spec(short_name: str, prefixes: tuple[str, ...]) -> tuple[str, tuple[str, ...]]:
    """Text of ``pkg/Type``'s .msg file (Header shorthand rewritten) and its sorted deps."""
    key = (short_name, prefixes)
    with _cache_lock:
        cached = _spec_cache.get(key)
    if cached is not None:
        return cached
    package, name = split_type_name(short_name)
    path = _find_interface_file(package, name, ".msg", prefixes)
    if path is None:
        raise ConfigError(
            f"no definition of {package}/msg/{name} found: looked for share/{package}/msg/"
            f"{name}.msg and {package}/msg/{name}.msg under {list(prefixes)} (source the "
            "workspace, set AMENT_PREFIX_PATH or pass search_paths)")
    try:
        text = path.read_bytes().decode("utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"cannot read message definition {path}: {exc}") from exc
    own_header = _find_interface_file(package, "Header", ".msg", prefixes) is not None
    if package != "std_msgs" and not own_header:
        # ROS 1 style 'Header' means std_msgs/Header; spell it out so that every decoder
        # (mcap_ros2, rosbags) resolves it without knowing the shorthand.
        text = _HEADER_FIELD_RE.sub(
            lambda m: f"{m.group(1)}{m.group(2)}std_msgs/Header{m.group(3) or ''}{m.group(4)}",
            text)
    deps: set[str] = set()
    for match in _FIELD_TYPE_RE.finditer(text):
        field_type = match.group(1)
        if field_type in _PRIMITIVE_TYPES:
            continue
        deps.add(field_type if "/" in field_type else f"{package}/{field_type}")
    spec = (text, tuple(sorted(deps)))
    with _cache_lock:
        _spec_cache[key] = spec
    return spec


def message_definition(type_name: str, search_paths: Sequence[str] | None = None) -> str:
    """Full ros2msg definition text of a message type, as rosbag2 writes it into MCAP schemas.

    The text is the type's ``.msg`` file verbatim, then for every nested type, once, in the
    order of a depth-first walk over the alphabetically sorted field types::

        \\n================================================================================
        MSG: pkg/Type
        <pkg/Type's .msg text>

    Parameters
    ----------
    type_name : str
        ``"pkg/msg/Type"`` (or ``"pkg/Type"``), e.g. ``"quad_msgs/msg/QuadState"``.
    search_paths : sequence of str, optional
        Install prefixes to search for ``share/<pkg>/msg/<Type>.msg`` (also
        ``<prefix>/<pkg>/msg/<Type>.msg``, i.e. a source tree). Default: the entries of
        ``AMENT_PREFIX_PATH``, then ``sys.prefix``.

    Returns
    -------
    str
        The concatenated definition (cached per type and search path).

    Raises
    ------
    ConfigError
        The type name is malformed, a definition file is missing, or nesting is too deep.
    """
    prefixes = _search_prefixes(search_paths)
    key = (type_name, prefixes)
    with _cache_lock:
        cached = _definition_cache.get(key)
    if cached is not None:
        return cached
    package, name = split_type_name(type_name)
    seen: set[str] = set()

    def append_recursive(short_name: str, depth: int) -> str:
        if depth <= 0:
            raise ConfigError(f"message definition of {type_name} nests deeper than "
                              f"{_MAX_DEFINITION_DEPTH} levels (recursive type?)")
        text, deps = _load_spec(short_name, prefixes)
        parts = [text]
        for dep in deps:
            if dep not in seen:
                seen.add(dep)
                parts.append("\n" + DEFINITION_SEPARATOR + f"MSG: {dep}\n")
                parts.append(append_recursive(dep, depth - 1))
        return "".join(parts)

    result = append_recursive(f"{package}/{name}", _MAX_DEFINITION_DEPTH)
    with _cache_lock:
        _definition_cache[key] = result
    return result


def type_description_hash(type_name: str, search_paths: Sequence[str] | None = None) -> str:
    """The RIHS01 type hash rosidl generated for a type (``share/<pkg>/msg/<Type>.json``).

    Returns ``""`` when no generated ``.json`` is found (rosbag2 then records ``""`` too).
    """
    import json

    try:
        package, name = split_type_name(type_name)
    except ConfigError:
        return ""
    path = _find_interface_file(package, name, ".json", _search_prefixes(search_paths))
    if path is None:
        return ""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        for entry in data.get("type_hashes", []):
            if entry.get("type_name") == f"{package}/msg/{name}":
                return str(entry.get("hash_string", ""))
    except (OSError, ValueError, AttributeError, TypeError):
        pass
    return ""


def message_class(type_name: str) -> type:
    """``"pkg/msg/Type"`` -> the generated Python class ``pkg.msg.Type``.

    Raises
    ------
    ConfigError
        Malformed name, or the package/type is not installed.
    """
    parts = type_name.split("/")
    if len(parts) == 2:
        parts = [parts[0], "msg", parts[1]]
    if len(parts) != 3 or not all(parts):
        raise ConfigError(f"message type {type_name!r} is not of the form 'pkg/msg/Type'")
    try:
        return getattr(importlib.import_module(f"{parts[0]}.{parts[1]}"), parts[2])
    except (ImportError, AttributeError) as exc:
        raise ConfigError(f"message type {type_name} is not available in this environment "
                          f"(is its package built and sourced?): {exc}") from None
