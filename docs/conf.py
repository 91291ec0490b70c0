"""Sphinx configuration of the quad_mpc documentation (``make docs``; rosdoc2 reads it too,
see rosdoc2.yaml).

Markdown pages are read with MyST; the API reference comes from the numpydoc docstrings through
``sphinx.ext.napoleon``. Every Markdown page under this directory is in a glob toctree, so a
new page is picked up without editing the index.
"""

from __future__ import annotations

import sys
from pathlib import Path

from docutils import nodes
from docutils.parsers.rst import Directive

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

project = "quad_mpc"
author = "quad_mpc maintainers"
copyright = "quad_mpc maintainers"   # noqa: A001 - Sphinx's name for it

extensions = ["myst_parser", "sphinx.ext.autodoc", "sphinx.ext.napoleon",
              "sphinx.ext.viewcode"]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
root_doc = "index"
exclude_patterns = ["_build", "build"]

# MyST: GitHub-style heading anchors (``page.md#some-heading``) resolve, and a link to a
# page or anchor that does not exist is a warning (an error under ``-W``).
myst_heading_anchors = 4
myst_enable_extensions = ["colon_fence"]
suppress_warnings = ["myst.header"]   # pages start at ## after a title in prose

napoleon_google_docstring = False
napoleon_numpy_docstring = True
napoleon_use_rtype = False
napoleon_use_ivar = True     # "Attributes" as fields: autodoc documents the members once
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_default_options = {"members": True, "show-inheritance": False}

html_theme = "alabaster"

# State diagrams are ```mermaid blocks (rendered by GitHub and Foxglove-style viewers); Sphinx
# shows them as the text they are.
from pygments.lexers.special import TextLexer  # noqa: E402
from sphinx.highlighting import lexers  # noqa: E402

lexers["mermaid"] = TextLexer()
html_title = "quad_mpc"


def _plain_bars(app, what, name, obj, options, lines) -> None:
    """The docstrings are plain numpydoc text, where ``|x|`` is an absolute value or a norm,
    not a reStructuredText substitution: escape each ``|`` outside inline literals."""
    for i, line in enumerate(lines):
        parts = line.split("``")
        lines[i] = "``".join(p.replace("|", "\\|") if k % 2 == 0 else p
                             for k, p in enumerate(parts))


class CommandHelp(Directive):
    """``{command-help} analyze``: the ``--help`` text of an installed executable, run at build
    time, so the CLI reference is what the tool prints. A tool that fails is a build error."""

    required_arguments = 1

    def run(self) -> list:
        import subprocess

        exe = self.arguments[0]
        out = subprocess.run([exe, "--help"], capture_output=True, text=True, timeout=120)
        if out.returncode != 0:
            raise self.error(f"{exe} --help exited {out.returncode}: {out.stderr[-500:]}")
        text = out.stdout or out.stderr
        return [nodes.literal_block(text, text)]


def setup(app) -> dict:
    app.connect("autodoc-process-docstring", _plain_bars)
    app.add_directive("command-help", CommandHelp)
    return {"parallel_read_safe": True}
