"""quad_mpc.bag.provenance: package version and git revision of a recording."""

from __future__ import annotations

import re

import quad_mpc
from quad_mpc.bag.provenance import git_revision, package_version


def test_package_version_is_the_package_attribute():
    assert package_version() == quad_mpc.__version__


def test_git_revision_is_a_sha_or_unknown():
    revision = git_revision()
    assert revision == "unknown" or re.fullmatch(r"[0-9a-f]{40}", revision)
