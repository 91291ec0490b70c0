"""Dropouts: a realtime ``mpc_node`` fed at 50 Hz loses its measurements and its reference.

The wall-clock latencies (last measurement -> MODE_STALE_STATE, reference end + timeout ->
MODE_STALE_REFERENCE) are figures: on a loaded machine a starved node or test process delays
them without bound. What holds at any load, and is counted for the test to assert:

- ``normal ticks on the last measurement``: the node's control ticks that still controlled
  normally from the last measurement before it went stale (its statuses carry the measurement's
  stamp); the timer ticks at most once per period, so within ``state_timeout`` of receiving it
  there are at most ``state_timeout / Ts + 2`` of them however late each one runs;
- ``normal after stale reference``: statuses in a normal mode after the first
  MODE_STALE_REFERENCE and before a new reference was sent (the node decides on its clock,
  which only moves on: once stale, it stays stale until a reference is renewed).
"""

from __future__ import annotations

import time

import numpy as np

from quad_mpc.ros import conversions as cv
from quad_msgs.msg import MpcStatus
from quad_mpc.testing import Proc, ros_context

from quad_mpc.testing.faults import (FaultInjector, HOVER, NORMAL, TS, check_command,
                                     hover_reference, stop_and_report)

#: [s] the longest wait for a mode change (detection, resumption) before it counts as missed.
WAIT = 30.0


def dropout_campaign(n_cycles: int, state_timeout: float = 0.2,
                     reference_timeout: float = 0.5, gap: float = 0.5) -> dict:
    """A realtime mpc_node; measurement dropouts of ``gap`` s, then references that end."""
    fig = {"state cycles": 0, "state detected": 0, "state latency": [],
           "state latency received": [], "state early": 0, "wrong command or mode": 0,
           "state resumed": 0, "state resume latency": [],
           "reference cycles": 0, "reference detected": 0, "reference latency": [],
           "reference early": 0, "reference resumed": 0, "reference resume latency": [],
           "normal ticks on the last measurement": [], "normal after stale reference": 0,
           "commands": 0, "non_finite": 0, "out_of_bounds": 0, "alive": False,
           "exit_code": None, "traceback": False}
    # Fed with wall-clock stamps and no simulator: the controller runs on wall time.
    args = ["--ros-args", "-p", "mode:=realtime", "-p", "use_sim_time:=false",
            "-p", f"state_timeout:={state_timeout}",
            "-p", f"reference_timeout:={reference_timeout}"]
    with Proc("mpc_node", args) as proc, ros_context() as ctx:
        client = FaultInjector(ctx, "dropout_injector")
        feed = client.start_feed()
        try:
            client.start_normal_control(proc)

            def statuses_since(k: int):
                return client.statuses[k:]

            for _ in range(n_cycles):
                # ---- measurement dropout
                fig["state cycles"] += 1
                k_on = len(client.statuses)
                feed["on"] = True
                client.spin_for(0.3)
                feed["on"] = False
                last = feed["last"]
                k0, c0 = len(client.statuses), len(client.controls)

                def went_stale(status: MpcStatus, last: int = last) -> bool:
                    # stamped at or after the last measurement: not a stale status of a gap
                    # in the feed itself (a starved test process) that arrived only now
                    return (status.mode == MpcStatus.MODE_STALE_STATE
                            and cv.time_to_ns(status.header.stamp) >= last)

                found = client.spin_until(
                    lambda: any(went_stale(s) for _, s in statuses_since(k0)), WAIT)
                if found:
                    fig["state detected"] += 1
                    recv, status = next((r, s) for r, s in statuses_since(k0) if went_stale(s))
                    latency = (cv.time_to_ns(status.header.stamp) - last) * 1e-9
                    fig["state latency"].append(latency)
                    fig["state latency received"].append((recv - last) * 1e-9)
                    if latency < state_timeout - 0.002:
                        fig["state early"] += 1
                client.spin_until(lambda: False, max(0.0, gap - (time.time_ns() - last) * 1e-9))
                fig["normal ticks on the last measurement"].append(sum(
                    1 for _, s in statuses_since(k_on)
                    if s.mode in NORMAL and cv.time_to_ns(s.header.stamp) == last))
                # during the gap: normal control from the last measurement, then stale state
                # with hover thrust and level attitude (nothing else)
                for _, status in statuses_since(k0):
                    if status.mode not in NORMAL | {MpcStatus.MODE_STALE_STATE}:
                        fig["wrong command or mode"] += 1
                for _, msg in client.controls[c0:]:
                    u = check_command(msg, fig)
                    if cv.time_to_ns(msg.header.stamp) - last > (state_timeout + TS) * 1e9 \
                            and not np.array_equal(u, HOVER):
                        fig["wrong command or mode"] += 1
                resume = time.time_ns()
                feed["on"] = True
                k1 = len(client.statuses)
                if client.spin_until(lambda: any(s.mode in NORMAL and cv.time_to_ns(
                        s.header.stamp) >= resume for _, s in statuses_since(k1)), WAIT):
                    fig["state resumed"] += 1
                    recv = next(r for r, s in statuses_since(k1) if s.mode in NORMAL
                                and cv.time_to_ns(s.header.stamp) >= resume)
                    fig["state resume latency"].append((recv - resume) * 1e-9)

                # ---- reference ends
                fig["reference cycles"] += 1
                start = time.time_ns()
                short = hover_reference(start, n=4, dt=0.1)     # last sample at start + 0.3 s
                deadline = start + int((0.3 + reference_timeout) * 1e9)
                k0, c0 = len(client.statuses), len(client.controls)
                client.pub_ref.publish(short)
                found = client.spin_until(lambda: any(
                    s.mode == MpcStatus.MODE_STALE_REFERENCE for _, s in statuses_since(k0)),
                    0.3 + reference_timeout + WAIT)
                if found:
                    fig["reference detected"] += 1
                    recv = next(r for r, s in statuses_since(k0)
                                if s.mode == MpcStatus.MODE_STALE_REFERENCE)
                    fig["reference latency"].append((recv - deadline) * 1e-9)
                    if recv < deadline:
                        fig["reference early"] += 1
                client.spin_for(0.1)
                for _, msg in client.controls[c0:]:
                    check_command(msg, fig)
                modes = [s.mode for _, s in statuses_since(k0)]
                if MpcStatus.MODE_STALE_REFERENCE in modes:
                    first = modes.index(MpcStatus.MODE_STALE_REFERENCE)
                    fig["normal after stale reference"] += sum(
                        1 for m in modes[first:] if m in NORMAL)
                renewed = time.time_ns()
                k1 = len(client.statuses)
                client.pub_ref.publish(hover_reference(renewed, n=400, dt=10.0))
                if client.spin_until(lambda: any(
                        s.mode in NORMAL and cv.time_to_ns(s.header.stamp) >= renewed
                        for _, s in statuses_since(k1)), WAIT):
                    fig["reference resumed"] += 1
                    recv = next(r for r, s in statuses_since(k1) if s.mode in NORMAL
                                and cv.time_to_ns(s.header.stamp) >= renewed)
                    fig["reference resume latency"].append((recv - renewed) * 1e-9)
            fig["alive"] = proc.popen.poll() is None
        finally:
            client.close()
        stop_and_report(proc, fig)
    return fig
