"""Re-record ``bags/sample``: the paper configuration's step to (3, 2, -5) m under the constant
input disturbance 0.1, 20 s through the four node processes (``make sample``).

Re-record it whenever the controller or a node parameter changes: CI replays it with
``replay bags/sample --regression``, which fails on any difference of the fresh controller.
"""

from __future__ import annotations

import shutil
import sys
import tempfile
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    from quad_mpc.ros import launch
    from quad_mpc.scenario import Scenario
    from quad_mpc.tools.reproduce.cases import variant

    args = sys.argv[1:] if argv is None else argv
    target = Path(args[0] if args else "bags/sample")
    scenario = variant(Scenario.load("step"), "sample", "paper", 0.1)
    with tempfile.TemporaryDirectory(prefix="quad_sample_") as tmp:
        run = launch.run_ros(scenario, Path(tmp) / "sample")
        if not run.ok:
            print(f"sample: the run failed, {run.exit_codes}; {target} left unchanged",
                  file=sys.stderr)
            return 1
        if target.exists():
            shutil.rmtree(target)
        shutil.copytree(run.bag_dir, target)
    print(f"sample: recorded {target}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
