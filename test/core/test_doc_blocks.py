"""Every shell block of the README and the guides is run by a test or says why it is not."""

from __future__ import annotations

import pytest

from doc_blocks import ROOT, shell_blocks


@pytest.mark.parametrize("block", shell_blocks(),
                         ids=lambda b: f"{b.path.relative_to(ROOT)}:{b.line}")
def test_each_shell_block_is_run_or_says_why_not(block):
    assert block.mark in ("doc-test", "not-run"), (
        f"{block.path}:{block.line}: a shell block needs <!-- doc-test: NAME (test file) --> "
        "or <!-- not-run: reason --> on the line before it")
    assert block.text, f"{block.path}:{block.line}: {block.mark} without a name or reason"
    if block.mark == "doc-test":
        name, where = block.text.split(" ", 1)
        test_file = ROOT / where.strip("()")
        assert test_file.is_file(), f"{block.path}:{block.line}: no test file {test_file}"
        assert f'doc_block("{name}")' in test_file.read_text(), (
            f"{test_file} does not run the block {name}")


def test_every_relative_link_of_the_readme_names_a_file():
    """The README is not part of the Sphinx site (which checks its own pages' links)."""
    import re

    text = (ROOT / "README.md").read_text(encoding="utf-8")
    links = re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", text)
    local = [link for link in links if "://" not in link]
    assert local, "no relative links found"
    missing = [link for link in local if not (ROOT / link).exists()]
    assert missing == [], missing
