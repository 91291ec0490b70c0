"""``fly``: one lockstep run of a scenario through the ROS graph, recorded and analysed."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

from quad_sim.errors import QuadError


@dataclass
class Flight:
    """What one :func:`fly` run left: the bag, its analysis and the verdict.

    Attributes
    ----------
    scenario : quad_mpc.scenario.Scenario
        The scenario flown (with the ``controller`` and changes applied).
    bag : Path
        The recorded bag directory (MCAP).
    metrics : dict
        ``AnalysisResult.to_json()`` of the bag (keys documented in docs/bags.md), e.g.
        ``metrics["tracking"]["xyz"]["rmse"]`` [m]; empty if the run left no readable bag.
    verdict : quad_mpc.analysis.verdict.Verdict
        ``ok``, ``degraded`` or ``lost`` (``verdict.level``), with the reasons.
    exit_codes : dict
        Node process -> exit code.
    logs : Path
        Directory of the node logs (``<bag>_logs``).
    wall_time : float
        Wall time of the run [s].
    error : str
        Why the run did not complete ("" if it did).
    """

    scenario: Any
    bag: Path
    metrics: dict = field(default_factory=dict)
    verdict: Any = None
    exit_codes: dict = field(default_factory=dict)
    logs: Path | None = None
    wall_time: float = 0.0
    error: str = ""

    @property
    def ok(self) -> bool:
        """Every node exited with 0 and the verdict is ``ok``."""
        return not self.error and self.verdict is not None and self.verdict.level == "ok"

    def logs_text(self) -> list[tuple[str, str]]:
        """``(file name, text)`` of every node log of the run."""
        if self.logs is None or not Path(self.logs).is_dir():
            return []
        return [(p.relative_to(self.logs).as_posix(), p.read_text(errors="replace")[-20_000:])
                for p in sorted(Path(self.logs).rglob("*.log"))]


def as_scenario(scenario: Any, controller: str | Mapping[str, Any] | None = None,
                **changes: Any) -> Any:
    """The :class:`~quad_mpc.scenario.Scenario` that :func:`fly` flies.

    Parameters
    ----------
    scenario : Scenario, mapping or str
        A scenario, a scenario mapping (the YAML schema of docs/configuration.md), or the name
        of a packaged scenario (``"circle"``) or a path to a YAML file.
    controller : str or mapping, optional
        A controller preset name (``"fast"``, ``"paper"``), or a mapping that replaces the
        scenario's ``controller`` section (``{"preset": "paper", "mpc": {"N": 20}}``).
    **changes
        Top-level scenario keys to replace (``duration=2.0``).

    Raises
    ------
    quad_sim.errors.ConfigError
        The result is not a valid scenario (the message names the key).
    """
    from quad_mpc.scenario import Scenario

    if isinstance(scenario, Scenario):
        if controller is None and not changes:
            return scenario
        data = scenario.to_mapping()
    elif isinstance(scenario, Mapping):
        data = dict(scenario)
    else:
        data = Scenario.load(scenario).to_mapping()
    if isinstance(controller, str):
        data["controller"] = {"preset": controller}
    elif controller is not None:
        data["controller"] = dict(controller)
    data.update(changes)
    return Scenario.from_mapping(data)


def fly(scenario: Any, controller: str | Mapping[str, Any] | None = None, *,
        bag_dir: Path, domain_id: int | None = None, timeout: float = 300.0,
        **changes: Any) -> Flight:
    """Fly ``scenario`` through the four node processes in lockstep, record it, analyse the
    bag and judge the run.

    Parameters
    ----------
    scenario, controller, **changes
        As for :func:`as_scenario`.
    bag_dir : Path
        Bag directory to create (removed first if it exists); the node logs go to
        ``<bag_dir>_logs``.
    domain_id : int, optional
        ROS domain of the run's processes (default: ``ROS_DOMAIN_ID``).
    timeout : float
        Longest wall time of the run [s].

    Returns
    -------
    Flight
        A run that did not complete is returned too: ``error`` says why and the verdict is
        ``lost``.

    Raises
    ------
    quad_sim.errors.ConfigError
        Not a valid scenario.

    Examples
    --------
    >>> flight = fly("circle", "fast", bag_dir=tmp / "bag", duration=2.0)  # doctest: +SKIP
    >>> flight.verdict.level, flight.metrics["tracking"]["xyz"]["rmse"]    # doctest: +SKIP
    ('ok', 0.05...)
    """
    from quad_mpc.analysis import evaluate, extract
    from quad_mpc.analysis.verdict import classify
    from quad_mpc.ros import launch

    s = as_scenario(scenario, controller, **changes)
    bag_dir = Path(bag_dir)
    flight = Flight(s, bag_dir, logs=bag_dir.parent / f"{bag_dir.name}_logs")
    try:
        run = launch.run_ros(s, bag_dir, timeout=timeout, domain_id=domain_id)
        flight.exit_codes, flight.logs, flight.wall_time = run.exit_codes, run.logs, \
            run.wall_time
        if not run.ok:
            flight.error = f"node exit codes {run.exit_codes} (logs in {run.logs})"
    except (QuadError, OSError) as exc:
        flight.error = f"{type(exc).__name__}: {exc}"
    data = result = None
    try:
        data = extract(bag_dir)
        result = evaluate(data)
        flight.metrics = result.to_json()
    except (QuadError, ValueError, OSError) as exc:
        flight.error = flight.error or f"{type(exc).__name__}: {exc}"
    position_error = None if result is None else result.position - result.reference
    flight.verdict = classify(data, flight.error, position_error)
    return flight
