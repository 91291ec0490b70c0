"""The project's configuration files: where ``config/`` is, and how its YAML files are read
(a key given twice in one mapping is an error, not a silent overwrite)."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any, Mapping

import yaml

from quad_sim.errors import ConfigError


def config_dir() -> Path:
    """The project's ``config/`` directory (source tree, else the installed share dir)."""
    here = Path(__file__).resolve().parents[2] / "config"
    if here.is_dir():
        return here
    try:
        from ament_index_python.packages import get_package_share_directory

        return Path(get_package_share_directory("quad_mpc")) / "config"
    except Exception as exc:  # noqa: BLE001 - any lookup failure means "not installed"
        raise ConfigError(f"cannot find quad_mpc's config directory: {exc}") from None


class _UniqueKeyLoader(yaml.SafeLoader):
    """safe_load that refuses a key given twice in one mapping (PyYAML keeps the last one
    silently: two fleet vehicles of the same name would become one)."""

    def construct_mapping(self, node, deep=False):  # noqa: ANN001 - PyYAML's signature
        seen: dict[Any, Any] = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=True)
            try:
                first = seen.setdefault(key, key_node.start_mark.line + 1)
            except TypeError:   # an unhashable key: PyYAML's own error follows
                continue
            if first != key_node.start_mark.line + 1:
                raise ConfigError(f"line {key_node.start_mark.line + 1}: key {key!r} is "
                                  f"given twice in one mapping (first on line {first})")
        return super().construct_mapping(node, deep=deep)


def load_yaml(path: str | Path) -> dict:
    """Read a YAML mapping with a clear error for missing files, syntax errors and keys given
    twice in one mapping."""
    p = Path(path)
    try:
        data = yaml.load(p.read_text(), Loader=_UniqueKeyLoader)  # noqa: S506 - a SafeLoader
    except FileNotFoundError:
        raise ConfigError(f"{p}: no such file") from None
    except ConfigError as exc:
        raise ConfigError(f"{p}: {exc}") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{p}: invalid YAML: {exc}") from None
    if not isinstance(data, Mapping):
        raise ConfigError(f"{p}: expected a mapping at the top level")
    return dict(data)


def load_preset(name: str) -> dict:
    """``config/<name>.yaml``'s ``mpc:`` and ``estimator:`` sections."""
    if not re.fullmatch(r"[A-Za-z0-9_.-]+", str(name)):
        raise ConfigError(f"controller preset must be a plain name, got {name!r}")
    path = config_dir() / f"{name}.yaml"
    if not path.is_file():
        known = sorted(p.stem for p in config_dir().glob("*.yaml"))
        raise ConfigError(f"unknown controller preset {name!r}; known: {known}")
    data = load_yaml(path)
    return {"mpc": dict(data.get("mpc") or {}), "estimator": dict(data.get("estimator") or {})}


__all__ = ["config_dir", "load_preset", "load_yaml"]
