"""The shipped Foxglove layouts are the generated ones and name only topics that exist."""

import json
import re
from pathlib import Path

import pytest

from quad_mpc.topics import TOPICS
from quad_mpc.viewer import layouts
from quad_mpc.viewer.scene import CHANNELS, channels

CONFIG = Path(__file__).resolve().parents[3] / "config" / "foxglove"


@pytest.mark.parametrize("kind", sorted(layouts.LAYOUT_FILES))
def test_shipped_file_is_the_generated_layout(kind):
    shipped = (CONFIG / layouts.LAYOUT_FILES[kind]).read_text(encoding="utf-8")
    assert shipped == layouts.layout_json(kind), (
        "regenerate: python -m quad_mpc.viewer.layouts config/foxglove")


FLEET = {c for ns in layouts.fleet_namespaces() for c in channels(ns).values()}


@pytest.mark.parametrize("kind,names", [("live", set(CHANNELS.values())),
                                        ("bag", set(TOPICS.values())), ("fleet", FLEET)])
def test_layout_names_only_served_topics(kind, names):
    text = layouts.layout_json(kind)
    data = json.loads(text)
    used = set(re.findall(r'"(/[a-z0-9_/]+?)(?:\.[a-z_.]+)?"', text))
    assert used, "no topic found"
    assert used <= names, used - names
    assert data["version"] == 1


def test_unknown_layout_is_refused():
    with pytest.raises(ValueError, match="live"):
        layouts.layout("nope")


def test_cli_writes_both(tmp_path):
    assert layouts.main([str(tmp_path)]) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(layouts.LAYOUT_FILES.values())


def test_the_fleet_layout_shows_every_vehicle_of_the_example():
    text = layouts.layout_json("fleet")
    for ns in ("/uav1", "/uav2", "/uav3"):
        for role in ("body", "flown_path", "reference_path", "predicted_path"):
            assert f'"{channels(ns)[role]}"' in text
