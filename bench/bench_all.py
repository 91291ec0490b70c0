"""Every speed figure of issue "Speed", each beside its target, in one command.

    scripts/run.sh python bench/bench_all.py            # or: make bench (about 6 min)
    scripts/run.sh python bench/bench_all.py --quick    # without the ROS runs and the demo

Prints (figures are measured, never asserted; they depend on the machine and its load, so the
load average is printed with each part and at the end):

1. the controller step (estimator + MPC), fast configuration N = M = 30, circle, for the OSQP and
   the DAQP backend and CVXPY (``bench/bench_controller.py --quick``): p50 <= 0.10 ms,
   p99 <= 0.25 ms, >= 20x faster than CVXPY at p50 in the same run, the same first move (to
   the solver tolerance). CVXPY comes from requirements-bench.txt, installed on first use into
   ``build/bench-deps`` (outside the project environment);
2. the same closed loop: every Table 2 run in process with OSQP and DAQP (and OSQP solved to
   rounding), largest RMSE difference (``bench/bench_backends.py``; target 1e-6 m);
3. the in-process closed loop at 50 Hz (``quad_mpc.closed_loop.run``, the fast circle, 30 s):
   real-time factor per core (simulated time / CPU time of the process), target >= 100x, with
   the plant's Python loop (a single run in a fresh process) and with its compiled sub-steps
   (what a long-lived process such as a campaign worker switches to, ``quad_sim.kernel``);
4. the plant (``bench/bench_plant.py``);
5. the LTV MPC's step on the envelope configuration, at 1 and 3 rad/s, nominal and mismatched
   (``bench/bench_envelope.py --quick``): p99 <= 2 ms;
6. the ROS lockstep loop, recorder on (``bench/bench_lockstep.py --duration 30 --repeat 3``):
   >= 20x for the run at 50 Hz, start-up of a run <= 1 s, CPU and messages per control step;
   and the floor under it: a bare round trip between two rclpy processes
   (``bench/bench_dds_floor.py``);
7. ``make demo``'s wall time (``reproduce``, environment built): target <= 60 s.

A full run (not ``--quick``, which measures only a part) then writes what it printed into
docs/performance.md, between the lines ``<!-- bench:start -->`` and ``<!-- bench:end -->``,
with the machine (``uname -m``, CPU model, core count) and the load average at the start and
the end, replacing the figures there: the page holds the last measured figures only.
"""

from __future__ import annotations

import os

# "Per core": one BLAS thread. OpenBLAS would otherwise spread the QP's small matrix-vector
# products over every CPU, costing more CPU than it saves wall time (set before numpy loads).
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import importlib.util  # noqa: E402
import io  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from quad_mpc import closed_loop  # noqa: E402
from quad_mpc.scenario import Scenario  # noqa: E402
from quad_mpc.tools import reproduce  # noqa: E402

#: Targets of issue "Speed" (printed beside each figure).
TARGET_IN_PROCESS_RTF = 100.0
TARGET_DEMO_S = 60.0
BENCH_DEPS = ROOT / "build" / "bench-deps"
#: The performance page and the markers around its generated section.
PAGE = ROOT / "docs" / "performance.md"
START, END = "<!-- bench:start -->", "<!-- bench:end -->"


def _load() -> str:
    return f"load average {os.getloadavg()[0]:.1f}"


def machine() -> str:
    """The machine in one line: ``uname -m``, the CPU model of /proc/cpuinfo, the core count."""
    model = platform.processor() or "CPU model unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{platform.machine()}, {model}, {os.cpu_count()} cores"


def figures_section(output: str, machine: str, when: str, load_start: str,
                    load_end: str) -> str:
    """The generated section of the performance page: the printed figures and their setting."""
    return (f"{START}\n"
            f"Measured by `make bench` on {when}, on {machine}; {load_start} at the start, "
            f"{load_end} at the end.\n\n"
            f"```text\n{output.strip()}\n```\n{END}")


def write_figures(page: Path, section: str) -> None:
    """Replace the section between :data:`START` and :data:`END` of ``page`` by ``section``.

    Raises
    ------
    ValueError
        If the page does not hold each marker exactly once, ``START`` first (the page is then
        left as it was).
    """
    text = page.read_text(encoding="utf-8")
    if text.count(START) != 1 or text.count(END) != 1 or text.index(START) > text.index(END):
        raise ValueError(f"{page}: needs one line {START} and, after it, one line {END} "
                         "around the generated figures")
    head, rest = text.split(START)
    tail = rest.split(END)[1]
    page.write_text(head + section + tail, encoding="utf-8")


class _Tee(io.TextIOBase):
    """sys.stdout that also keeps what was written (the figures for the page)."""

    def __init__(self, stream) -> None:
        self.stream, self.kept = stream, io.StringIO()

    def write(self, text: str) -> int:
        self.kept.write(text)
        return self.stream.write(text)

    def flush(self) -> None:
        self.stream.flush()


def bench_env() -> dict[str, str]:
    """The environment of the bench scripts: the repository and, if installed, build/bench-deps
    on PYTHONPATH."""
    paths = [str(ROOT)] + ([str(BENCH_DEPS)] if BENCH_DEPS.is_dir() else [])
    paths += [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p]
    return {**os.environ, "PYTHONPATH": os.pathsep.join(paths)}


def ensure_cvxpy() -> None:
    """Install requirements-bench.txt into build/bench-deps unless CVXPY is importable."""
    if importlib.util.find_spec("cvxpy") is not None or (BENCH_DEPS / "cvxpy").is_dir():
        return
    print(f"installing requirements-bench.txt into {BENCH_DEPS} (CVXPY baseline; once)",
          flush=True)
    done = subprocess.run([sys.executable, "-m", "pip", "install", "--quiet",
                           "--disable-pip-version-check", "--no-deps", "--target",
                           str(BENCH_DEPS), "-r", str(ROOT / "requirements-bench.txt")])
    if done.returncode:
        print("  could not install it: the CVXPY column is skipped", flush=True)


def in_process(duration: float, repeat: int) -> None:
    """Real-time factor of the in-process loop, fast configuration (50 Hz), both backends, the
    plant's Python loop and its compiled sub-steps."""
    print(f"\n=== in-process closed loop, fast configuration (50 Hz control, 1 kHz RK4), "
          f"circle, {duration:.0f} s simulated, best of {repeat} ({_load()})")
    print(f"  {'backend':<7} {'plant':<9} {'RTF per core':>12} {'':7} {'RTF wall':>9}  "
          f"(target >= {TARGET_IN_PROCESS_RTF:.0f}x per core)")
    base = reproduce.variant(Scenario.load("circle"), "bench_fast", "fast", 0.1,
                             duration=duration)
    saved = os.environ.get("QUAD_SIM_NUMBA")
    try:
        for plant in ("Python", "compiled"):
            os.environ["QUAD_SIM_NUMBA"] = "0" if plant == "Python" else "1"
            if plant == "compiled":
                closed_loop.run(base.with_mpc(solver="daqp"))      # loads the kernels once
            for solver in ("daqp", "osqp"):
                s = base.with_mpc(solver=solver)
                sim = s.n_steps * s.control_period
                cpu, wall = [], []
                for _ in range(max(1, repeat)):
                    c0 = time.process_time()
                    run = closed_loop.run(s)
                    cpu.append(time.process_time() - c0)
                    wall.append(run.wall_time)
                per_core = sim / min(cpu)
                mark = "met" if per_core >= TARGET_IN_PROCESS_RTF else "NOT met"
                default = " (default)" if solver == base.mpc_config().solver else ""
                print(f"  {solver:<7} {plant:<9} {per_core:11.1f}x {mark:7} "
                      f"{sim / min(wall):8.1f}x  (wall, median "
                      f"{sim / statistics.median(wall):.1f}x){default}", flush=True)
    finally:
        if saved is None:
            os.environ.pop("QUAD_SIM_NUMBA", None)
        else:
            os.environ["QUAD_SIM_NUMBA"] = saved


def script(name: str, *args: str) -> None:
    """Run another bench script of this directory (same interpreter, same environment)."""
    print(f"\n=== bench/{name} {' '.join(args)} ({_load()})", flush=True)
    # line by line through print: shown as it comes, and kept for the page
    with subprocess.Popen([sys.executable, str(ROOT / "bench" / name), *args], cwd=ROOT,
                          env=bench_env(), stdout=subprocess.PIPE, text=True) as proc:
        for line in proc.stdout:
            print(line, end="", flush=True)
    if proc.returncode:
        raise subprocess.CalledProcessError(proc.returncode, proc.args)


def demo() -> None:
    """Wall time of what ``make demo`` runs (``reproduce``), into a temporary directory."""
    print(f"\n=== make demo (reproduce: Table 2 through ROS one at a time, sweeps in process; "
          f"{_load()})", flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.monotonic()
        done = subprocess.run(["reproduce", "--out", str(Path(tmp) / "demo")], cwd=ROOT,
                              capture_output=True, text=True)
        wall = time.monotonic() - t0
    mark = "met" if wall <= TARGET_DEMO_S else "NOT met"
    status = "" if done.returncode == 0 else f" (exit code {done.returncode})"
    print(f"  wall time {wall:.1f} s (target <= {TARGET_DEMO_S:.0f} s: {mark}){status}; "
          f"{_load()} at the end", flush=True)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=30.0,
                        help="simulated seconds of the in-process runs (default 30)")
    parser.add_argument("--repeat", type=int, default=3, help="in-process runs per case")
    parser.add_argument("--quick", action="store_true",
                        help="skip the ROS lockstep runs and make demo")
    args = parser.parse_args(argv)
    when, load_start = time.strftime("%Y-%m-%d %H:%M %Z"), _load()
    tee = sys.stdout = _Tee(sys.stdout)
    try:
        run_all(args)
    finally:
        sys.stdout = tee.stream
    if not args.quick:
        write_figures(PAGE, figures_section(tee.kept.getvalue(), machine(), when, load_start,
                                            _load()))
        print(f"figures written to {PAGE.relative_to(ROOT)}")


def run_all(args: argparse.Namespace) -> None:
    """Every part, printed."""
    print(f"speed figures, {time.strftime('%Y-%m-%d %H:%M')}, {_load()} on {os.cpu_count()} "
          f"CPUs (other load inflates every figure), OPENBLAS_NUM_THREADS="
          f"{os.environ['OPENBLAS_NUM_THREADS']}")
    ensure_cvxpy()
    script("bench_controller.py", "--quick", "--scenario", "circle")
    script("bench_backends.py")
    in_process(args.duration, args.repeat)
    script("bench_plant.py", "--repeats", "3", "--substeps", "2000")
    script("bench_envelope.py", "--quick")
    if not args.quick:
        script("bench_lockstep.py", "--duration", "30", "--repeat", "3")
        script("bench_dds_floor.py", "--round-trips", "3000", "--repeat", "3")
        demo()
    print(f"\ndone, {_load()}")


if __name__ == "__main__":
    main()
