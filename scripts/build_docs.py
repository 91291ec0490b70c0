"""``make docs``: the Sphinx site into build/docs/html, warnings as errors (a broken internal
link or cross-reference is one).

Sphinx and MyST (requirements-docs.txt) are installed on first use into build/docs-deps,
outside the project environment: Sphinx pins docutils below the version the environment holds,
and nothing else (tests, demo, nodes) may see another docutils.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEPS = ROOT / "build" / "docs-deps"
REQUIREMENTS = ROOT / "requirements-docs.txt"


def ensure_deps() -> None:
    stamp = DEPS / ".requirements"
    wanted = REQUIREMENTS.read_text()
    if stamp.is_file() and stamp.read_text() == wanted:
        return
    subprocess.run([sys.executable, "-m", "pip", "install", "--quiet", "--upgrade",
                    "--target", str(DEPS), "-r", str(REQUIREMENTS)], check=True)
    stamp.write_text(wanted)


def main(argv: list[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    out = Path(args[0]) if args else ROOT / "build" / "docs"
    ensure_deps()
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [str(DEPS), str(ROOT), os.environ.get("PYTHONPATH", "")]), "MPLBACKEND": "Agg"}
    cmd = [sys.executable, "-m", "sphinx", "-E", "-W", "--keep-going", "-q", "-b", "html",
           "-d", str(out / "doctrees"), str(ROOT / "docs"), str(out / "html")]
    code = subprocess.run(cmd, env=env).returncode
    if code == 0:
        print(f"docs: {out / 'html' / 'index.html'}")
    return code


if __name__ == "__main__":
    sys.exit(main())
