"""``mpc_node``'s parameters for a controller plugin, and the controller it builds (ROS-free).

The node's parameters are :class:`~quad_mpc.config.nodes.MpcNodeParams` plus, for a plugin
``name`` other than ``mpc``, a section ``name`` holding the plugin's ``Settings`` (so its
settings are the ROS parameters ``name.<field>``, with the schema's descriptions, units and
ranges). The ``mpc`` plugin's settings are the ``mpc`` section itself. The control period of
every controller is ``mpc.Ts`` (the period the simulator's ``control_period`` must equal).
"""

from __future__ import annotations

import dataclasses
from typing import Any

from pydantic import create_model

from quad_sim.config.base import build, quantity
from quad_mpc.config.nodes import NODES, MpcNodeParams, NodeSpec
from quad_mpc.controllers.guard import GuardedController, SafeController
from quad_mpc.controllers.registry import DEFAULT, installed, load, make
from quad_mpc.estimator import EstimatorConfig
from quad_mpc.mpc import MpcConfig
from quad_sim.errors import ConfigError
from quad_sim.params import VehicleParams


def _with_sections(names: list[str]) -> type[MpcNodeParams]:
    fields: dict[str, Any] = {}
    for name in names:
        if name == DEFAULT:
            continue
        settings = load(name).Settings
        fields[name] = (settings, quantity(settings(), f"settings of the {name} controller "
                                           f"({settings.__doc__ or ''})".strip()))
    if not fields:
        return MpcNodeParams
    return create_model("MpcNodeParams_" + "_".join(names), __base__=MpcNodeParams,
                        __doc__=MpcNodeParams.__doc__, **fields)


def node_spec(name: Any) -> NodeSpec:
    """``mpc_node``'s NodeSpec flying the controller ``name``: its settings become the
    (run-time writable) parameters ``name.*``.

    A name that is not installed or fails to load keeps the plain parameters (the node then
    flies :class:`SafeController`, see :func:`build_controller`).
    """
    spec = NODES["mpc_node"]
    if not isinstance(name, str) or name == DEFAULT:
        return spec
    try:
        schema = _with_sections([name])
    except ConfigError:
        return spec
    return dataclasses.replace(spec, schema=schema, writable=spec.writable + (f"{name}.",))


def help_spec() -> tuple[NodeSpec, list[str]]:
    """``mpc_node --help``: the spec with the sections of every installed controller that
    loads, and one line per controller that does not."""
    good, problems = [], []
    for name in installed():
        try:
            load(name)
            good.append(name)
        except ConfigError as exc:
            problems.append(str(exc))
    spec = NODES["mpc_node"]
    writable = spec.writable + tuple(f"{n}." for n in good if n != DEFAULT)
    return (dataclasses.replace(spec, schema=_with_sections(good), writable=writable),
            problems)


def build_controller(params: MpcNodeParams, vehicle: VehicleParams,
                     measured: tuple[int, ...], realtime: bool) -> GuardedController:
    """The guarded controller ``params.controller`` names, from the node's parameters.

    An unknown controller, or one that fails to import or to build, is not an exception here:
    the result flies :class:`SafeController` (every step the safe command, counted as a fault
    whose reason is that one-line error, which names the installed controllers). Real-time
    mode (``realtime``) makes a step slower than ``mpc.Ts`` a fault too.
    """
    name = params.controller
    ts = build(MpcConfig, params.mpc).Ts
    context = dict(measured=measured, estimator=build(EstimatorConfig, params.estimator),
                   estimator_mode=params.estimator_mode, deterministic=not realtime)
    settings = params.mpc if name == DEFAULT else getattr(params, name, None)
    try:
        controller = make(name, vehicle, ts, settings, **context)
    except ConfigError as exc:
        if name == DEFAULT:
            raise   # the node's own settings: refused, as every bad parameter
        controller = SafeController(vehicle, ts, str(exc))
        controller.measured = measured
    return GuardedController(controller, budget=ts if realtime else None)


__all__ = ["build_controller", "help_spec", "node_spec"]
