"""The handshake's JSON keys are written in quad_mpc/lockstep/ only (one copy of each rule):
anything else builds and reads the messages through :mod:`quad_mpc.lockstep`."""

import re
from dataclasses import fields
from pathlib import Path

from quad_mpc.lockstep import Announcement, Confirmation

ROOT = Path(__file__).resolve().parents[3]
#: Where the keys may be written: the package, and the tests that check its JSON form.
ALLOWED = (ROOT / "quad_mpc" / "lockstep", ROOT / "test" / "core" / "lockstep")
#: Keys only the handshake uses: any quoted occurrence is a second copy of the protocol.
OWN = ("control_readers", "protocol_version")
#: Keys the handshake shares with other mappings (the recorder's run_config metadata, message
#: field names): a second copy reads or writes them as a JSON key of a handshake message.
SHARED = tuple(sorted({f.name for cls in (Announcement, Confirmation) for f in fields(cls)}
                      - set(OWN)))


def _offences(path: Path) -> list[str]:
    text = path.read_text(encoding="utf-8", errors="replace")
    found = []
    for key in OWN:
        if re.search(rf"[\"']{key}[\"']", text):
            found.append(key)
    # a handshake key next to json.loads/json.dumps or a run_config/controller String
    for m in re.finditer(r"json\.(loads|dumps)\((.{0,400})", text, re.S):
        window = m.group(2)
        for key in ("run_token", "control_period", "node"):
            if re.search(rf"[\"']{key}[\"']\s*[\]:,)]", window) and (
                    "run_token" in window or "\"node\"" in window):
                found.append(f"{key} (json)")
    return found


def test_the_protocol_keys_occur_only_in_the_lockstep_package():
    assert SHARED and OWN
    offences = {}
    for folder in ("quad_mpc", "bench", "test", "scripts", "examples"):
        for path in sorted((ROOT / folder).rglob("*.py")):
            if any(path.is_relative_to(a) for a in ALLOWED):
                continue
            found = _offences(path)
            if found:
                offences[str(path.relative_to(ROOT))] = found
    assert offences == {}, ("handshake JSON keys written outside quad_mpc/lockstep/ "
                            f"(use Announcement/Confirmation): {offences}")


def test_the_check_finds_a_second_copy(tmp_path):
    copy = tmp_path / "copy.py"
    copy.write_text('import json\ntoken = json.loads(text)["run_token"]\n'
                    'x = {"control_readers": 1}\n')
    assert _offences(copy) == ["control_readers", "run_token (json)"]
