"""(Needs the plant.wind scenario key, not yet wired.) Steady error under constant wind, and tracking error under Dryden turbulence, per
controller model and estimator (in process, quad_mpc.closed_loop).

    scripts/run.sh python -m bench.bench_wind [--models hover,ltv] [--quick]

Prints, per model: the mean position error over the second half of a hover at (0, 0, -4) in a
constant north wind of 0-5 m/s (the wind reaches the vehicle through its drag on the airspeed,
quad_sim.wind), for the preset's estimator and for the paper's input model; then the RMS and
max 3-D error on the radius-2 m circle at 1 rad/s (config/scenarios/envelope.yaml) under
light, moderate and severe Dryden turbulence on a 3 m/s mean wind.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from quad_mpc import closed_loop
from quad_mpc.scenario import Scenario

PRESET = {"hover": "fast", "ltv": "envelope", "nmpc": "envelope"}


def fly(model: str, estimator: dict, wind: dict, trajectory: dict, x0: list,
        duration: float) -> tuple[np.ndarray, float, float]:
    """(mean error (3,) over the second half, RMS and max 3-D error over it) [m]."""
    scenario = Scenario.from_mapping({
        "name": "bench_wind", "duration": duration,
        "controller": {"preset": PRESET[model], "mpc": {"model": model},
                       "estimator": estimator},
        "plant": {"initial_state": x0, "wind": wind}, "trajectory": trajectory})
    run = closed_loop.run(scenario)
    ref = scenario.build_trajectory().sample_many(run.t).position
    late = run.t >= duration / 2
    err = run.states[late, :3] - ref[late]
    norm = np.linalg.norm(err, axis=1)
    return err.mean(axis=0), float(np.sqrt((norm ** 2).mean())), float(norm.max())


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--models", default="hover,ltv", help="comma-separated mpc.model list")
    parser.add_argument("--quick", action="store_true", help="winds 0, 2.5, 5 m/s only")
    args = parser.parse_args(argv)
    speeds = (0.0, 2.5, 5.0) if args.quick else (0.0, 1.0, 2.0, 3.0, 4.0, 5.0)
    hover = {"type": "setpoint", "position": [0.0, 0.0, -4.0]}
    at_hover = [0.0, 0.0, -4.0] + [0.0] * 9
    print("steady error |mean e| [m] over t in [10, 20] s, constant north wind")
    print(f"{'model':6s} {'estimator':14s} " + " ".join(f"{s:>8.1f}" for s in speeds))
    for model in args.models.split(","):
        for name, est in (("preset", {}), ("input (paper)", {"disturbance_model": "input"})):
            row = [np.linalg.norm(fly(model, est, {"mean": [s, 0.0, 0.0]}, hover, at_hover,
                                      20.0)[0]) for s in speeds]
            print(f"{model:6s} {name:14s} " + " ".join(f"{v:8.2e}" for v in row))
    circle = {"type": "circle", "radius": 2.0, "omega": 1.0, "altitude": 4.0}
    on_circle = [0.0, 2.0, -4.0] + [0.0] * 9
    print("\nDryden turbulence, 3 m/s mean wind, circle r = 2 m at 1 rad/s, 2 periods:"
          " RMS / max 3-D error [m] over the second")
    for model in args.models.split(","):
        for intensity in ("light", "moderate", "severe"):
            wind = {"mean": [3.0, 0.0, 0.0],
                    "turbulence": {"intensity": intensity, "altitude": 4.0, "seed": 1}}
            _, rms, mx = fly(model, {}, wind, circle, on_circle, 4 * np.pi)
            print(f"{model:6s} {intensity:9s} rms {rms:.4f} max {mx:.4f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
