"""The controller's supervision (quad_mpc.supervision), driven with explicit times."""

import doctest
import math

import numpy as np

from quad_mpc import supervision
from quad_mpc.modes import ControlMode
from quad_mpc.mpc import MpcStatus
from quad_mpc.stamps import MAX_STAMP_NS, Cause
from quad_mpc.supervision import Supervisor
from quad_mpc.trajectories import SampledTrajectory
from quad_sim.params import VehicleParams

TS = 20_000_000


def _traj(n=11, dt=0.1):
    return SampledTrajectory(0.0, dt, np.zeros((n, 3)), np.zeros(n), None)


def _sup(**kw) -> Supervisor:
    base = dict(realtime=False, wait_for_reference=True, state_timeout=0.5,
                reference_timeout=1.0, stamp_tolerance_ns=10 ** 9)
    base.update(kw)
    return Supervisor(VehicleParams(), TS, 30, **base)


def test_example_runs():
    assert doctest.testmod(supervision).failed == 0


def test_lockstep_waits_for_the_reference_then_answers():
    sup = _sup()
    assert sup.take(0, "y0", wall=10.0).kind == "defer"
    assert sup.due(wall=10.5, reference_wait=2.0) is None
    sup.set_reference(_traj(), 0)
    a = sup.due(wall=10.6, reference_wait=2.0)
    assert (a.kind, a.stamp, a.y, a.note) == ("control", 0, "y0", "")
    assert a.reference is sup.reference and sup.due(11.0, 2.0) is None
    assert sup.take(TS, "y1", wall=11.0).reference is sup.reference
    hover = _sup(wait_for_reference=False)
    assert hover.take(0, "y", 0.0).reference is None


def test_reference_wait_runs_out():
    sup = _sup()
    sup.take(0, "y", wall=0.0)
    a = sup.due(wall=2.1, reference_wait=2.0)
    assert a.reference is None and "hovering" in a.note


def test_reference_order_range_and_skipped_revisions():
    sup = _sup()
    assert sup.check_reference(5, 0, 1, None) is None
    assert sup.check_reference(5, 0, 1, None) is Cause.DUPLICATE
    assert sup.check_reference(4, 0, 9, None) is Cause.OUT_OF_ORDER
    assert sup.check_reference(5, 0, 4, None) is None and sup.revisions_skipped == 2
    assert sup.check_reference(MAX_STAMP_NS + 1, 0, 0, None) is Cause.OUT_OF_RANGE
    assert sup.check_reference(3 * 10 ** 9, 0, 0, now_ns=10 ** 9) is Cause.FUTURE
    assert sup.totals()["rejected_duplicate"] == 1 and sup.lost() == 2


def test_shifted_reference_and_its_end():
    sup = _sup()
    pos = np.zeros((11, 3))
    pos[:, 0] = np.arange(11)
    traj = SampledTrajectory(0.0, 0.1, pos, np.zeros(11), None)
    sup.set_reference(traj, start_ns=2 * 10 ** 9)
    assert math.isclose(sup.reference_end, 3.0)
    # trajectory time 0.5 s is time 2.5 s
    np.testing.assert_allclose(sup.reference.sample_many([2.5]).position[0, 0], 5.0)


def test_realtime_stale_state_and_reference():
    sup = _sup(realtime=True)
    assert sup.tick(0, wall=0.0) is None
    assert sup.take(TS, "y", wall=1.0).kind == "latest"
    a = sup.tick(TS, wall=1.1)
    assert a.kind == "control" and a.mode is None
    safe = sup.tick(5 * TS, wall=1.6)
    assert (safe.kind, safe.stamp, safe.mode) == ("safe", 5 * TS, ControlMode.STALE_STATE)
    sup.take(2 * TS, "y", wall=2.0)
    assert sup.mark_stale(wall=2.05) and not sup.mark_stale(wall=2.06)
    assert sup.tick(2 * TS, wall=2.07).kind == "safe"
    sup.take(3 * TS, "y", wall=3.0)
    sup.set_reference(_traj(n=2, dt=0.01), 0)          # ends at 0.01 s
    late = sup.tick(2 * 10 ** 9, wall=3.01)
    assert late.mode is ControlMode.STALE_REFERENCE and late.reference is None
    assert not _sup().mark_stale(0.0)                   # lockstep: never stale


def test_measurement_stamp_rules():
    lock, rt = _sup(), _sup(realtime=True)
    assert lock.measurements.check(0) is None
    assert lock.measurements.check(3 * 10 ** 9) is Cause.FUTURE     # step limit
    assert lock.measurements.check(3 * TS) is None and lock.measurements.missing == 2
    assert rt.measurements.check(0, now_ns=10 ** 9) is Cause.STALE
    assert not lock.answerable(MAX_STAMP_NS - TS) and lock.answerable(0)


def test_bounds_safe_command_counts_and_totals():
    sup = _sup()
    inside = sup.safe_u.copy()
    assert sup.bounded(inside) is None
    out = sup.bounded(np.array([np.nan, 1e9, -1e9, 0.0]))
    assert np.all(out >= sup.lower) and np.all(out <= sup.upper)
    assert sup.solved(0, MpcStatus.SHIFTED_PLAN, fallback=True)
    assert not sup.solved(TS, MpcStatus.OK, fallback=False)
    assert sup.stop_stamp() == 2 * TS and _sup().stop_stamp() == 0
    np.testing.assert_array_equal(sup.safe(), [VehicleParams().hover_thrust, 0, 0, 0])
    assert sup.rejected() == 1
    t = sup.totals(foreign_missing=3)
    assert (t["solver_failures_total"], t["fallbacks_total"], t["rejected_inputs_total"],
            t["messages_lost_total"]) == (1, 2, 1, 3)
    assert "rejected_not_awaited" not in t and t["stamp_rejections_total"] == 0
