"""The pytest plugin of :mod:`quad_mpc.testing` (entry point ``pytest11``: ``quad_mpc``).

Installing quad_mpc makes these fixtures available in every pytest session; nothing runs
unless a test asks for one (``-p no:quad_mpc`` turns the plugin off).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Callable, Iterator

import pytest

from quad_mpc.testing.domain import reserve_domain
from quad_mpc.testing.flight import Flight, fly as _fly
from quad_mpc.testing.graph import RosGraph

#: Per test item: objects whose ``report_sections()`` go into the report of a failed phase.
_SOURCES = pytest.StashKey[list]()


def _attach(request: pytest.FixtureRequest, source: Any) -> None:
    request.node.stash.setdefault(_SOURCES, []).append(source)


@pytest.hookimpl(wrapper=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo) -> Iterator:
    """A failed setup, call or teardown gets each process's output as a report section; the
    processes are stopped first, so that what they log when stopped is in it too."""
    report = yield
    if report.failed:
        for source in item.stash.get(_SOURCES, []):
            source.close()
            for title, text in source.report_sections():
                report.sections.append((f"quad_mpc: {title}", text))
    return report


@pytest.fixture
def ros_domain(monkeypatch: pytest.MonkeyPatch) -> Iterator[int]:
    """A ROS domain of the test's own: ``ROS_DOMAIN_ID`` is set to it for the test (the
    processes it starts inherit it) and the loopback-only DDS profile is selected.

    The domain is reserved machine-wide (:func:`quad_mpc.testing.reserve_domain`), so tests
    in parallel (``pytest -n``, other sessions) never share one.
    """
    from quad_mpc.ros.dds import configure_dds

    env = dict(os.environ)
    configure_dds(env)
    for key in set(os.environ) - set(env):
        monkeypatch.delenv(key)
    for key, value in env.items():
        if os.environ.get(key) != value:
            monkeypatch.setenv(key, value)
    with reserve_domain() as reservation:
        monkeypatch.setenv("ROS_DOMAIN_ID", str(reservation.domain_id))
        yield reservation.domain_id


@pytest.fixture
def ros_graph(request: pytest.FixtureRequest, ros_domain: int,
              tmp_path: Path) -> Iterator[RosGraph]:
    """A :class:`~quad_mpc.testing.RosGraph` on the test's domain: ``ros_graph.start(...)``
    starts nodes as processes and waits until they are on the graph; every process is
    stopped after the test, and on a failure each one's output is in the report."""
    graph = RosGraph(tmp_path / "ros_graph", domain_id=ros_domain)
    _attach(request, graph)
    try:
        yield graph
    finally:
        graph.close()


class _Flights:
    def __init__(self) -> None:
        self.flights: list[Flight] = []

    def close(self) -> None:
        """Nothing runs after a flight."""

    def report_sections(self) -> list[tuple[str, str]]:
        return [(f"fly {f.scenario.name}: {name}", text) for f in self.flights
                for name, text in f.logs_text()]


@pytest.fixture
def fly(request: pytest.FixtureRequest, ros_domain: int,
        tmp_path: Path) -> Callable[..., Flight]:
    """``fly(scenario, controller=None, **changes)``: :func:`quad_mpc.testing.fly` on the
    test's domain, the bag under ``tmp_path``; returns the :class:`~quad_mpc.testing.Flight`.
    On a failure the run's node logs are in the report."""
    flights = _Flights()
    _attach(request, flights)

    def run(scenario: Any, controller: Any = None, *, timeout: float = 300.0,
            **changes: Any) -> Flight:
        bag = tmp_path / f"flight_{len(flights.flights) + 1}"
        flight = _fly(scenario, controller, bag_dir=bag, domain_id=ros_domain,
                      timeout=timeout, **changes)
        flights.flights.append(flight)
        return flight

    return run


def pytest_report_header(config: pytest.Config) -> str:
    return (f"quad_mpc.testing: a reserved ROS domain per test; DDS profile "
            f"{os.environ.get('QUAD_MPC_DDS_PROFILE') or 'loopback'}")
