"""The documentation site builds with warnings as errors: every page (the glob toctrees take
new ones), every internal link and anchor, and the API reference from the docstrings."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def test_the_docs_build_without_a_warning(tmp_path):
    out = subprocess.run([sys.executable, str(ROOT / "scripts" / "build_docs.py"),
                          str(tmp_path)], capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    html = tmp_path / "html"
    pages = {p.relative_to(html).as_posix() for p in html.rglob("*.html")}
    for page in ("index.html", "guides/by_hand.html", "reference/nodes.html",
                 "guides/getting_started.html", "guides/controllers.html",
                 "guides/testing.html", "guides/campaigns.html", "performance.html",
                 "configuration.html"):
        assert page in pages, sorted(pages)
    assert any(p.startswith("api/") for p in pages)
    assert "quad_mpc.startwait.StartWait" in (html / "api" / "5_tools.html").read_text()
