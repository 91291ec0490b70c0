"""quad_mpc.deps: a missing dependency is one line naming it and the install step."""

from __future__ import annotations

import subprocess
import sys

import pytest

from quad_mpc.deps import load_main


def test_a_missing_package_is_one_line_and_exit_1(tmp_path, monkeypatch, capsys):
    (tmp_path / "needs_missing.py").write_text("import no_such_package_q7\n\ndef main():\n"
                                               "    return 0\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    assert load_main("tool", "needs_missing") == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no_such_package_q7" in err[0] and "rosdep install" in err[0]


def test_known_import_names_are_given_as_distributions(tmp_path, monkeypatch, capsys):
    (tmp_path / "needs_fox.py").write_text("import foxglove.no_such_module_q7\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    assert load_main("viewer", "needs_fox") == 1
    assert "'foxglove-sdk'" in capsys.readouterr().err or "foxglove" in capsys.readouterr().err


def test_present_modules_load_and_own_modules_are_not_dependencies():
    assert load_main("analyze", "quad_mpc.tools.analyze").__name__ == "main"
    with pytest.raises(ModuleNotFoundError):
        load_main("x", "quad_mpc.no_such_module")


def test_an_executable_without_its_dependency_says_so_without_a_traceback(tmp_path):
    # A package that shadows a real dependency and fails to import, as a broken install would.
    (tmp_path / "rich").mkdir()
    (tmp_path / "rich" / "__init__.py").write_text("raise ModuleNotFoundError(name='rich')\n")
    code = ("import sys; sys.path.insert(0, %r); from quad_mpc.tools.entry import reproduce; "
            "sys.exit(reproduce())" % str(tmp_path))
    out = subprocess.run([sys.executable, "-c", code, "--help"], capture_output=True,
                         text=True, timeout=120)
    assert out.returncode == 1, out.stderr
    assert "Traceback" not in out.stderr and "missing Python package 'rich'" in out.stderr
