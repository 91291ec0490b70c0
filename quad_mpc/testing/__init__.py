"""Launch-free integration tests of quad_mpc graphs with pytest (docs/guides/testing.md).

Installing quad_mpc registers the pytest plugin :mod:`quad_mpc.testing.plugin` (entry point
``pytest11``), whose fixtures any test can ask for:

- ``ros_domain``: a ROS domain reserved for the test machine-wide (parallel workers of
  ``pytest -n`` and other sessions never share one), with the loopback-only DDS profile;
- ``ros_graph``: a :class:`RosGraph` on that domain: ``start`` node processes (the package's
  or the user's own executables) and wait until they are on the graph with their topics,
  :meth:`~RosGraph.probe` a topic, wait for endpoints; the processes are stopped after the
  test and, if it failed, their output is in the report;
- ``fly``: ``fly(scenario, controller=...)`` flies a lockstep run through the four node
  processes and returns a :class:`Flight` (bag, metrics, verdict).

The same objects work without pytest (benches, campaigns): :class:`RosGraph`, :func:`fly`,
:func:`reserve_domain`. :mod:`quad_mpc.testing.faults` (imported on its own) sends forged
measurements and references to a running ``mpc_node``.
"""

from quad_mpc.testing.domain import DomainReservation, DomainsExhausted, reserve_domain
from quad_mpc.testing.flight import Flight, as_scenario, fly
from quad_mpc.testing.graph import (READY_TIMEOUT, GraphTimeout, Proc, RosGraph, TopicProbe,
                                    missing_subscribers, ros_context, spin_until,
                                    wait_for_output, wait_for_subscribers)

__all__ = ["DomainReservation", "DomainsExhausted", "Flight", "GraphTimeout", "Proc",
           "READY_TIMEOUT", "RosGraph", "TopicProbe", "as_scenario", "fly", "missing_subscribers",
           "reserve_domain", "ros_context", "spin_until", "wait_for_output",
           "wait_for_subscribers"]
