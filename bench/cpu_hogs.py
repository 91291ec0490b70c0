"""CPU-bound busy loops beside other work: the load of the reliability campaigns and of
``scripts/test-under-load.sh``.

    python3 bench/cpu_hogs.py N CMD [ARG...]   # run CMD beside N hogs; CMD's exit code

The hogs are this process's own children, killed by pid when the block (or CMD) ends, also on
Ctrl-C (exit 130) and SIGTERM (143).
"""

from __future__ import annotations

import contextlib
import signal
import subprocess
import sys
from typing import Iterator

USAGE = "usage: python3 bench/cpu_hogs.py N CMD [ARG...]  (CMD beside N busy loops)"


@contextlib.contextmanager
def cpu_hogs(n: int) -> Iterator[list[subprocess.Popen]]:
    """``n`` CPU-bound processes (busy loops) while the block runs; killed by pid after it."""
    procs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(n)]
    try:
        yield procs
    finally:
        for p in procs:
            p.kill()
            p.wait()


def _terminated(signum: int, frame) -> None:  # noqa: ARG001 - handler signature
    raise SystemExit(128 + signum)


def main(argv: list[str]) -> int:
    if argv[:1] in (["-h"], ["--help"]):
        print(USAGE)
        return 0
    if len(argv) < 2 or not argv[0].isdigit():
        print(USAGE, file=sys.stderr)
        return 2
    signal.signal(signal.SIGTERM, _terminated)
    try:
        with cpu_hogs(int(argv[0])):
            return subprocess.call(argv[1:])
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
