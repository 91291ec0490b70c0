"""The runs of a reproduction and the paper's numbers they are compared with."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

__all__ = ["Case", "D_SWEEP", "N_SWEEP", "PAPER_FIG3", "PAPER_TABLE2", "PRESETS",
           "TRAJECTORIES", "build_cases", "variant"]

#: The paper's Table 2 (percent; the paper does not define the normalization).
PAPER_TABLE2 = {
    ("circle", True): (2.3320, 2.8844, 0.8866), ("circle", False): (2.3321, 2.8878, 1.2029),
    ("helix", True): (2.2526, 1.2278, 2.1067), ("helix", False): (2.2524, 1.2281, 2.9558),
    ("complex_helix", True): (1.0628, 2.5308, 1.3508),
    ("complex_helix", False): (1.0628, 2.5308, 1.3508),
}
#: The paper's Figure 3 text: "RMSE ... remain exactly the same ... 5.13 %, 5.11 % and 3.09 %"
#: for every disturbance 0.1 .. 1.
PAPER_FIG3 = {"x": 5.13, "y": 5.11, "z": 3.09}
PAPER_DISTURBANCE = 0.1
TRAJECTORIES = ("circle", "helix", "complex_helix")
PRESETS = ("paper", "fast")
N_SWEEP = (10, 15, 20, 30, 40, 50)
D_SWEEP = tuple(round(0.1 * k, 1) for k in range(1, 11))


@dataclass
class Case:
    """One scenario to run and where it belongs in the report.

    Attributes
    ----------
    scenario : Scenario or Fleet
        A fleet (quad_mpc.fleet) flies every vehicle in one graph: one record per vehicle.
    group : str
        ``"table2"``, ``"fig2"``, ``"fig3"`` or ``"user"``.
    labels : dict
        What the report needs to place the run (trajectory, preset, disturbance, N, file).
    ros : bool
        Run through the ROS graph (else in process).
    """

    scenario: Any
    group: str
    labels: dict = field(default_factory=dict)
    ros: bool = True


def variant(base, name: str, preset: str | None = None, disturbance: float | None = None,
            mpc: dict | None = None, duration: float | None = None):
    """``base`` renamed, with another preset, constant input disturbance, MPC overrides or
    duration (``disturbance`` d > 0 is the bias [d, d, d, d] on u1..u4 from t = 0)."""
    from quad_mpc.scenario import Scenario

    m = base.to_mapping()
    m["name"] = name
    if preset is not None:
        m["controller"] = {"preset": preset}
    if mpc:
        m["controller"]["mpc"] = {**m["controller"].get("mpc", {}), **mpc}
    if disturbance is not None:
        m["plant"]["input_disturbances"] = (
            [{"kind": "constant", "value": [disturbance] * 4}] if disturbance > 0 else [])
    if duration is not None:
        m["duration"] = duration
    return Scenario.from_mapping(m)


def build_cases(full: bool, quick: bool, scenario_files: list[str],
                sweeps: bool = False) -> list[Case]:
    """The runs of a reproduction.

    Parameters
    ----------
    full : bool
        Include the Figure 2 (N) and Figure 3 (disturbance) sweeps, through the ROS graph.
    quick : bool
        10 s runs instead of one period (a smoke test; the report says so).
    scenario_files : list of str
        Run these scenario (or fleet) files instead of the paper's.
    sweeps : bool
        Include the sweeps, in process (what ``make demo`` does); ``full`` wins.
    """
    from quad_mpc.fleet import load_scenario
    from quad_mpc.scenario import Scenario

    if scenario_files:   # a fleet file is one case: one flight of every vehicle
        return [Case(load_scenario(f), "user", {"file": str(f)}) for f in scenario_files]
    short = 10.0 if quick else None
    cases: list[Case] = []
    for traj in TRAJECTORIES:
        base = Scenario.load(traj)
        for preset in PRESETS:
            for dist in (False, True):
                name = f"{traj}_{preset}_{'dist' if dist else 'nodist'}"
                s = variant(base, name, preset, PAPER_DISTURBANCE if dist else 0.0,
                            duration=short)
                cases.append(Case(s, "table2", {"trajectory": traj, "preset": preset,
                                                "disturbance": dist}))
    if full or sweeps:
        step = Scenario.load("step")
        for d in D_SWEEP:
            cases.append(Case(variant(step, f"step_paper_d{d:.1f}", "paper", d, duration=short),
                              "fig3", {"disturbance": d, "preset": "paper"}, ros=full))
        for n in N_SWEEP:
            cases.append(Case(variant(step, f"step_paper_N{n}", "paper", 0.0, {"N": n},
                                      duration=short), "fig2", {"N": n, "preset": "paper"},
                              ros=full))
    return cases
