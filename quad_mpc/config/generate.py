"""Files generated from the schema: the shipped ROS params files and docs/configuration.md.

``python -m quad_mpc.config --write`` regenerates them; tests check they are in sync.
"""

from __future__ import annotations

import math
import types
import typing
from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel

from quad_sim.config.base import unit_of
from quad_mpc.config.params import _nested_model, _strip, flatten, parameters

ROOT = Path(__file__).resolve().parents[2]
PRESETS = ("paper", "fast", "envelope")
HEADER = ("# ROS params file of the {preset} controller preset, for every node (--params-file).\n"
          "# Generated from config/{preset}.yaml by `python -m quad_mpc.config --write`; "
          "do not edit.\n")


def ros_params(preset: str) -> dict[str, Any]:
    """The ROS parameters of a controller preset, for every node (``/**:`` wildcard): the
    MPC and estimator settings (mpc_node) and the control period (sim_node)."""
    from quad_mpc.config.nodes import MpcNodeParams
    from quad_mpc.config.files import load_preset

    data = load_preset(preset)
    node = MpcNodeParams(mpc=data["mpc"], estimator=data["estimator"])
    params = {"control_period": node.mpc.Ts}
    params.update({k: v for k, v in parameters(node).items()
                   if k.startswith(("mpc.", "estimator."))})
    return {"/**": {"ros__parameters": params}}


def ros_params_text(preset: str) -> str:
    return HEADER.format(preset=preset) + yaml.safe_dump(ros_params(preset), sort_keys=False,
                                                         default_flow_style=None)


def _type_name(annotation: Any) -> str:
    plain = _strip(annotation)
    origin = typing.get_origin(plain)
    if origin is typing.Literal:
        return " \\| ".join(repr(a) for a in typing.get_args(plain))
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_type_name(a) for a in typing.get_args(plain))
    if origin is tuple:
        args = [a for a in typing.get_args(plain) if a is not Ellipsis]
        inner = _type_name(args[0]) if args else "any"
        return f"list of {inner}"
    if origin in (list, dict):
        return {list: "list", dict: "mapping"}[origin]
    if plain is type(None):
        return "null"
    return getattr(plain, "__name__", str(plain))


def _allowed(field: Any) -> str:
    parts = []
    for m in field.metadata:
        for attr, sym in (("ge", ">="), ("gt", ">"), ("le", "<="), ("lt", "<"),
                          ("min_length", "length >="), ("max_length", "length <=")):
            v = getattr(m, attr, None)
            if v is not None:
                parts.append(f"{sym} {v:.6g}" if isinstance(v, float) else f"{sym} {v}")
        if getattr(m, "pattern", None):
            parts.append(f"`{m.pattern}`")
    return ", ".join(parts)


def _default(value: Any) -> str:
    if isinstance(value, BaseModel):
        return ""
    if isinstance(value, float) and math.isinf(value):
        return "inf"
    if isinstance(value, tuple) and value and isinstance(value[0], tuple):  # soft limits
        return "{" + ", ".join(f"{e[0]}: [{e[1]:g}, {e[2]:g}]" for e in value) + "}"
    text = yaml.safe_dump(value, default_flow_style=True).strip()
    return text.removesuffix("\n...").strip().replace("|", "\\|")


def _rows(model: type[BaseModel], prefix: str, values: BaseModel) -> list[str]:
    rows = []
    for key, field in model.model_fields.items():
        name = f"{prefix}{key}"
        value = getattr(values, key)
        nested = _nested_model(field.annotation)
        if nested is not None and isinstance(value, BaseModel):
            rows.append(f"| `{name}` | section | | | | {field.description or ''} |")
            rows.extend(_rows(nested, f"{name}.", value))
            continue
        default = "required" if field.is_required() else f"`{_default(value)}`"
        rows.append(f"| `{name}` | {_type_name(field.annotation)} | {unit_of(field)} | "
                    f"{default} | {_allowed(field)} | {field.description or ''} |")
    return rows


TABLE = ("| key | type | unit | default | allowed | description |\n"
         "|---|---|---|---|---|---|")


def reference_text() -> str:
    """docs/configuration.md: the scenario-file and node-parameter reference."""
    from quad_mpc.config.estimator import EstimatorSchema
    from quad_mpc.config.mpc import MpcSchema
    from quad_mpc.config.nodes import NODES
    from quad_mpc.config.scenario import ScenarioSchema

    out = ["# Configuration reference", "",
           "Generated from the configuration schema (`quad_sim/config/`, `quad_mpc/config/`) "
           "by `python -m quad_mpc.config --write`; `test/core/config/test_generated.py` checks "
           "it is in sync. Every key is optional except `name`; an unknown key is an error that "
           "names the closest known keys.", "",
           "## Scenario files (`config/scenarios/*.yaml`)", "", TABLE,
           *_rows(ScenarioSchema, "", ScenarioSchema(name="example")), "",
           "## `controller.mpc` (overrides of the preset's `mpc:`)", "",
           "Defaults shown are the fast preset's (`config/fast.yaml`); the paper's are in "
           "`config/paper.yaml`. Why each value: [controller.md](controller.md).", "", TABLE,
           *_rows(MpcSchema, "controller.mpc.", MpcSchema()), "",
           "## `controller.estimator` (overrides of the preset's `estimator:`)", "", TABLE,
           *_rows(EstimatorSchema, "controller.estimator.", EstimatorSchema()), "",
           "## Node parameters", "",
           "The same sections as ROS parameters: a section is a name prefix (`vehicle.mass`), "
           "a list of numbers is an array (`-p mpc.input_weights:='[0.0, 3.0, 3.0, 0.0]'`), "
           "soft limits are one parameter per state (`-p mpc.soft_limits.phi:='[-0.5, "
           "0.5]'`, `[-.inf, .inf]` = none), and open structures are nested parameters: "
           "`-p trajectory.radius:=2.0`, `-p plant.input_disturbances.0.kind:=constant -p "
           "plant.input_disturbances.0.value:='[0.1, 0.1, 0.1, 0.1]'`. `<node> --help` prints "
           "the same list.", ""]
    for node, spec in NODES.items():
        out += [f"### {node}", "", f"{spec.summary}.", "",
                "| parameter | default | range | read-only | description |",
                "|---|---|---|---|---|"]
        for p in flatten(spec.schema, writable=spec.writable):
            name = f"{p.name}&lt;key&gt;" if p.dynamic else p.name
            default = "" if p.dynamic else f"`{_default(p.default)}`"
            rng = p.range_text.replace("|", "\\|")
            out.append(f"| `{name}` | {default} | {rng} | "
                       f"{'yes' if p.read_only else 'no'} | {p.description} |")
        out.append("")
    return "\n".join(out)


def generated_files() -> dict[Path, str]:
    """Path -> content of every generated file."""
    files = {ROOT / "config" / "ros" / f"{p}.yaml": ros_params_text(p) for p in PRESETS}
    files[ROOT / "docs" / "configuration.md"] = reference_text()
    return files


def write() -> list[Path]:
    written = []
    for path, text in generated_files().items():
        path.parent.mkdir(parents=True, exist_ok=True)
        if not path.is_file() or path.read_text() != text:
            path.write_text(text)
            written.append(path)
    return written


__all__ = ["generated_files", "reference_text", "ros_params", "ros_params_text", "write"]
