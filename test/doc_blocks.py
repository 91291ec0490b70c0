"""The shell blocks of the user docs (README.md and docs/guides/*.md), each marked as run by a
test (``<!-- doc-test: NAME (test file) -->``) or as not run with its reason
(``<!-- not-run: reason -->``) on the lines just before its opening fence."""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SHELL = ("bash", "sh", "shell", "console")
_BLOCK = re.compile(r"(?:<!--\s*(?P<mark>doc-test|not-run):\s*(?P<text>.*?)-->\s*\n)?"
                    r"```(?P<lang>[\w-]*)\n(?P<body>.*?)```", re.S)


@dataclass(frozen=True)
class Block:
    path: Path
    line: int
    lang: str
    mark: str | None      # "doc-test", "not-run" or None
    text: str             # the test's name or the reason
    body: str


def user_docs() -> list[Path]:
    return [ROOT / "README.md", *sorted((ROOT / "docs" / "guides").glob("*.md"))]


def blocks(path: Path) -> list[Block]:
    source = path.read_text(encoding="utf-8")
    return [Block(path, source.count("\n", 0, m.start("lang")) + 1, m["lang"], m["mark"],
                  " ".join((m["text"] or "").split()), m["body"])
            for m in _BLOCK.finditer(source)]


def shell_blocks() -> list[Block]:
    return [b for p in user_docs() for b in blocks(p) if b.lang in SHELL]


def doc_block(name: str) -> str:
    """The body of the block marked ``doc-test: NAME``."""
    found = [b for b in shell_blocks() if b.mark == "doc-test" and b.text.split()[0] == name]
    assert len(found) == 1, f"{len(found)} blocks marked doc-test: {name}"
    return found[0].body


def runnable(body: str, workdir: Path) -> str:
    """A block as a script run in ``workdir``: the one-time bootstrap left out (the suite runs
    in a built environment), ``source env.sh`` from the repository, ``config`` linked."""
    lines = []
    for line in body.splitlines():
        if line.strip().startswith("scripts/bootstrap.sh"):
            continue
        if line.strip().startswith("source env.sh"):
            line = f"source {ROOT}/env.sh && cd {workdir} && ln -sfn {ROOT}/config config"
        lines.append(line)
    return "\n".join(lines) + "\n"
