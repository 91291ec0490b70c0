"""mpc_node in-process (no DDS traffic needed): the controller parameter selects the plugin,
its settings are parameters under its name, and changing them at run time rebuilds it or is
refused with the reason."""

from __future__ import annotations

import pytest
from rclpy.parameter import Parameter

from quad_mpc.controllers import SafeController
from quad_mpc.ros.nodes.mpc_node import MpcNode
from quad_mpc.testing import ros_context

pytestmark = pytest.mark.ros


def _node(ctx, **params):
    overrides = [Parameter(k.replace("__", "."), value=v) for k, v in params.items()]
    return MpcNode(context=ctx, parameter_overrides=overrides)


def test_plugin_settings_are_parameters_and_change_at_run_time():
    with ros_context() as ctx:
        node = _node(ctx, controller="pid", pid__max_tilt=0.45)
        try:
            assert type(node.controller.controller).__name__ == "CascadedPid"
            assert node.get_parameter("pid.max_tilt").value == 0.45
            assert node.set_parameters([Parameter("pid.max_tilt", value=0.3)])[0].successful
            assert node.controller.controller.settings.max_tilt == 0.3
            refused = node.set_parameters([Parameter("pid.max_tilt", value=3.0)])[0]
            assert not refused.successful and "1.4" in refused.reason
            assert node.controller.controller.settings.max_tilt == 0.3
            # the node's own settings change at run time too
            assert node.set_parameters([Parameter("mpc.max_iter", value=3000)])[0].successful
        finally:
            node.destroy_node()


def test_unknown_controller_flies_the_safe_command():
    with ros_context() as ctx:
        node = _node(ctx, controller="nope")
        try:
            assert isinstance(node.controller.controller, SafeController)
            assert "installed" in node.controller.controller.reason
        finally:
            node.destroy_node()
