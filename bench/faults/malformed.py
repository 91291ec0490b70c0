"""Malformed messages: a lockstep ``mpc_node`` gets malformed ``/quad/measurement`` and
``/quad/reference`` messages interleaved with valid ones (see ``bench/faults/__init__.py``)."""

from __future__ import annotations

import math
import random

import numpy as np
from rclpy.duration import Duration

from quad_mpc.ros import conversions as cv
from quad_msgs.msg import MpcStatus, ReferenceTrajectory
from quad_mpc.testing import Proc, ros_context

from quad_mpc.testing.faults import (FaultInjector, HOVER, HOVER_Y, MEASURED, MS, check_command,
                                     hover_reference, stop_and_report)


MEASUREMENT_FAULTS = ("index order", "index subset", "index superset", "index out of range",
                      "duplicate index", "length mismatch", "nan", "inf", "huge", "empty",
                      "empty indices")
REFERENCE_FAULTS = ("length y", "length yaw", "velocity length", "partial velocity", "dt zero",
                    "dt negative", "dt nan", "dt inf", "t0 nan", "t0 inf", "nan sample",
                    "inf sample", "huge sample", "empty")


def malformed_measurement(rng: random.Random, kind: str) -> tuple[list[int], list[float]]:
    idx, vals = list(MEASURED), list(HOVER_Y)
    if kind == "index order":
        while idx == MEASURED:
            rng.shuffle(idx)
    elif kind == "index subset":
        idx = sorted(rng.sample(MEASURED, rng.randint(1, 5)))
        vals = vals[:len(idx)]
    elif kind == "index superset":
        idx = idx + [rng.choice([3, 4, 5, 9, 10, 11])]
        vals = vals + [0.0]
    elif kind == "index out of range":
        idx[rng.randrange(6)] = rng.randint(12, 255)
    elif kind == "duplicate index":
        i, j = rng.sample(range(6), 2)
        idx[i] = idx[j]
    elif kind == "length mismatch":
        vals = [0.0] * rng.choice([0, 1, 2, 3, 4, 5, 7, 8, 12, 100])
    elif kind in ("nan", "inf", "huge"):
        bad = {"nan": [math.nan], "inf": [math.inf, -math.inf],
               "huge": [1e300, -1e300, 1.7e308, 1.0000001e6, -5e7]}[kind]
        for _ in range(rng.randint(1, 3)):
            vals[rng.randrange(6)] = rng.choice(bad)
    elif kind == "empty":
        idx, vals = [], []
    elif kind == "empty indices":
        idx = []
    return idx, vals


def malformed_reference(rng: random.Random, kind: str) -> ReferenceTrajectory:
    n = rng.randint(2, 60)
    msg = hover_reference(0, n=n)
    if kind == "length y":
        msg.y = [0.0] * rng.choice([0, n - 1, n + 1])
    elif kind == "length yaw":
        msg.yaw = [0.0] * rng.choice([0, n - 1, n + 3])
    elif kind == "velocity length":
        msg.vx = msg.vy = msg.vz = [0.0] * rng.choice([1, n - 1, n + 1])
    elif kind == "partial velocity":
        msg.vx = [0.0] * n
    elif kind == "dt zero":
        msg.dt = rng.choice([0.0, -0.0])
    elif kind == "dt negative":
        msg.dt = rng.choice([-0.01, -1.0, -1e300, -math.inf])
    elif kind == "dt nan":
        msg.dt = math.nan
    elif kind == "dt inf":
        msg.dt = math.inf
    elif kind == "t0 nan":
        msg.t0 = math.nan
    elif kind == "t0 inf":
        msg.t0 = rng.choice([math.inf, -math.inf])
    elif kind in ("nan sample", "inf sample", "huge sample"):
        value = {"nan sample": math.nan, "inf sample": rng.choice([math.inf, -math.inf]),
                 "huge sample": rng.choice([1e300, -1e300, 2e6])}[kind]
        field = rng.choice(["x", "y", "z", "yaw", "vx"])
        if field == "vx":
            msg.vx = msg.vy = msg.vz = [0.0] * n
        arr = list(getattr(msg, field))
        arr[rng.randrange(n)] = value
        setattr(msg, field, arr)
    elif kind == "empty":
        msg.x = msg.y = msg.z = msg.yaw = []
    return msg


def malformed_campaign(n_per_topic: int, seed: int = 8) -> dict:
    """Malformed and valid messages, interleaved, to a lockstep mpc_node (own process)."""
    rng = random.Random(seed)
    events = ([("bad measurement", rng.choice(MEASUREMENT_FAULTS)) for _ in range(n_per_topic)]
              + [("bad reference", rng.choice(REFERENCE_FAULTS)) for _ in range(n_per_topic)]
              + [("measurement", "valid")] * n_per_topic
              + [("measurement", "extreme")] * max(1, n_per_topic // 10)
              + [("reference", "valid")] * max(1, n_per_topic // 10))
    rng.shuffle(events)
    fig = {"bad measurements": 0, "bad references": 0, "valid measurements": 0,
           "valid references": 0, "commands": 0, "non_finite": 0, "out_of_bounds": 0,
           "unanswered": 0, "wrong mode": 0, "uncounted rejections": 0, "rejected_total": 0,
           "expected_rejections": 0, "alive": False, "exit_code": None, "traceback": False,
           "kinds": {}}
    with Proc("mpc_node", ["--ros-args", "-p", "mode:=lockstep"]) as proc, \
            ros_context() as ctx:
        client = FaultInjector(ctx)
        try:
            assert client.wait_for_mpc_node(), proc.output()
            stamp = [0]
            expected = [0]

            def exchange(indices=MEASURED, values=HOVER_Y) -> MpcStatus | None:
                """One measurement -> its command and status (lockstep: exactly one each)."""
                s = stamp[0]
                stamp[0] += 20 * MS
                n_c, n_s = len(client.controls), len(client.statuses)
                client.measurement(s, indices, values)
                ok = client.spin_until(lambda: len(client.controls) > n_c
                                       and len(client.statuses) > n_s, 10.0)
                if not ok:
                    fig["unanswered"] += 1
                    return None
                for _, msg in client.controls[n_c:]:
                    check_command(msg, fig)
                assert len(client.controls) == n_c + 1 and len(client.statuses) == n_s + 1
                status = client.statuses[-1][1]
                assert cv.time_to_ns(status.header.stamp) == s
                assert cv.time_to_ns(client.controls[-1][1].header.stamp) == s
                fig["rejected_total"] = status.rejected_inputs_total
                return status

            stamp[0] = client.handshake(stamp[0])
            assert client.controls, proc.output()
            for _, msg in client.controls:
                check_command(msg, fig)
            for what, kind in events:
                fig["kinds"][kind] = fig["kinds"].get(kind, 0) + 1
                if what == "bad measurement":
                    fig["bad measurements"] += 1
                    expected[0] += 1
                    status = exchange(*malformed_measurement(rng, kind))
                    if status is not None:
                        u = np.array([client.controls[-1][1].u1, client.controls[-1][1].u2,
                                      client.controls[-1][1].u3, client.controls[-1][1].u4])
                        if (status.mode != MpcStatus.MODE_INVALID_INPUT
                                or not np.array_equal(u, HOVER)):
                            fig["wrong mode"] += 1
                        if status.rejected_inputs_total != expected[0]:
                            fig["uncounted rejections"] += 1
                elif what == "measurement":
                    fig["valid measurements"] += 1
                    values = HOVER_Y
                    if kind == "extreme":   # valid (|v| < 1e6), far from anything reasonable
                        values = [rng.uniform(-9e5, 9e5) for _ in range(3)] + [
                            rng.uniform(-1.5, 1.5), rng.uniform(-1.5, 1.5),
                            rng.uniform(-3.1, 3.1)]
                    status = exchange(MEASURED, values)
                    if status is not None and status.mode == MpcStatus.MODE_INVALID_INPUT:
                        fig["wrong mode"] += 1
                elif what == "bad reference":
                    fig["bad references"] += 1
                    expected[0] += 1
                    client.pub_ref.publish(malformed_reference(rng, kind))
                    # latched, depth 1: wait until it is counted before sending anything else
                    for _ in range(200):
                        status = exchange()
                        if status is not None and status.rejected_inputs_total >= expected[0]:
                            break
                    else:
                        fig["uncounted rejections"] += 1
                else:
                    fig["valid references"] += 1
                    # a new revision each: mpc_node takes a repeated one as a duplicate
                    client.pub_ref.publish(hover_reference(0, n=rng.randint(1, 200),
                                                     z=rng.uniform(-5.0, 0.0),
                                                     revision=fig["valid references"]))
                    client.pub_ref.wait_for_all_acked(Duration(seconds=2.0))
                    exchange()
            fig["expected_rejections"] = expected[0]
            fig["alive"] = proc.popen.poll() is None
        finally:
            client.close()
        stop_and_report(proc, fig)
    return fig
