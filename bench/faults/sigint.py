"""SIGINT to an ``mpc_node`` busy answering measurements."""

from __future__ import annotations

import math
import random
import shutil
import signal
import time

from quad_mpc.testing import Proc, ros_context

from quad_mpc.testing.faults import FaultInjector, MEASURED, MS, check_command, hover_reference


def sigint_campaign(n: int, seed: int = 3, limit: float = 2.5) -> dict:
    """SIGINT to a lockstep mpc_node while it answers a flood of measurements (Ctrl-C during
    a run): it must publish its final safe command and exit 0 within ``limit`` s."""
    rng = random.Random(seed)
    fig = {"attempts": 0, "clean": 0, "ignored": 0, "bad exit": 0, "stop seconds": [],
           "safe_stop seen": 0, "interrupted solves logged": 0, "commands": 0,
           "non_finite": 0, "out_of_bounds": 0}
    for _ in range(n):
        fig["attempts"] += 1
        with Proc("mpc_node", ["--ros-args", "-p", "mode:=lockstep"]) as proc, \
                ros_context() as ctx:
            client = FaultInjector(ctx, "sigint_injector")
            try:
                assert client.wait_for_mpc_node(), proc.output()
                stamp = client.handshake(0)
                # a moving target and noisy measurements keep the solver iterating
                client.pub_ref.publish(hover_reference(0, n=200, dt=0.05, x=[
                    3.0 * math.sin(0.05 * k) for k in range(200)], z=-3.0))
                signal_at = time.monotonic() + rng.uniform(0.1, 0.6)
                sent = exited = None
                while exited is None and time.monotonic() < signal_at + 5.0:
                    n_c = len(client.controls)
                    for _ in range(10):     # a burst keeps the node busy for ~20 ms
                        client.measurement(stamp, MEASURED, [rng.gauss(0.0, 0.2) for _ in
                                                             range(6)])
                        stamp += 20 * MS
                    if sent is None and time.monotonic() >= signal_at:
                        time.sleep(rng.uniform(0.0, 0.01))     # lands within the burst
                        proc.popen.send_signal(signal.SIGINT)
                        sent = time.monotonic()
                    client.spin_until(lambda: len(client.controls) >= n_c + 10
                                      or proc.popen.poll() is not None, 0.5)
                    if proc.popen.poll() is not None:
                        exited = time.monotonic()
                client.spin_for(0.1)
                for _, msg in client.controls:
                    check_command(msg, fig)
                if any(m.header.frame_id == "safe_stop" for _, m in client.controls):
                    fig["safe_stop seen"] += 1
            finally:
                client.close()
            if exited is None:
                fig["ignored"] += 1
                code = proc.stop(signal.SIGKILL)
            else:
                code = proc.popen.returncode
                fig["stop seconds"].append(exited - sent)
            out, err = proc.output()
            fig["interrupted solves logged"] += (out + err).count("Solver interrupted")
            if code != 0:
                fig["bad exit"] += 1
            elif exited - sent <= limit and "Traceback" not in out + err:
                fig["clean"] += 1
        shutil.rmtree(proc.dir, ignore_errors=True)
    return fig
