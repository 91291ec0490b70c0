"""Fleet scenarios (quad_mpc.fleet): the shipped example, the merge of a vehicle's section, and
one clear error for every kind of bad fleet file before anything starts."""

from __future__ import annotations

import pytest

from quad_mpc.fleet import Fleet, load_scenario, merge
from quad_mpc.config.files import load_yaml
from quad_mpc.scenario import Scenario
from quad_mpc.topics import namespace, role_of, topics_in, vehicles
from quad_sim.errors import ConfigError

BASE = {"name": "f", "duration": 2.0, "controller": {"preset": "fast"},
        "trajectory": {"type": "circle", "radius": 2.0}}


def fleet(**sections) -> dict:
    return {**BASE, "fleet": sections}


def test_the_shipped_example_has_three_vehicles_on_phase_shifted_circles():
    f = load_scenario("fleet_circles")
    assert isinstance(f, Fleet) and f.namespaces == ["/uav1", "/uav2", "/uav3"]
    phases = [s.trajectory.get("phase", 0.0) for _, s in f]
    assert phases[0] == 0.0 and 2.09 < phases[1] < 2.1 and 4.18 < phases[2] < 4.19
    assert len({s.seed for _, s in f}) == 3
    # Each vehicle starts at rest on its own first reference point.
    for _, s in f:
        first = s.build_trajectory().sample_many([0.0]).position[0]
        assert s.initial_state[:3] == pytest.approx(tuple(first), abs=1e-12)
    assert {s.duration for _, s in f} == {f.duration}
    assert f.vehicle("uav2").name == "fleet_circles_uav2"


def test_a_vehicle_section_is_merged_over_the_shared_sections():
    f = Fleet.from_mapping(fleet(a={}, b={"trajectory": {"phase": 1.0}, "seed": 5},
                                 c={"trajectory": {"type": "hover"}}))
    a, b, c = (s for _, s in f)
    assert a.trajectory["radius"] == 2.0 and a.seed == 0
    assert b.trajectory == {"type": "circle", "radius": 2.0, "phase": 1.0} and b.seed == 5
    assert c.trajectory == {"type": "hover"}          # another type replaces, not merges
    assert merge({"x": [1, 2], "m": {"k": 1, "j": 2}}, {"x": [3], "m": {"k": 4}}) == {
        "x": [3], "m": {"k": 4, "j": 2}}


def test_a_vehicle_scenario_is_the_scenario_flown_alone():
    f = Fleet.from_mapping(fleet(uav1={"seed": 3}))
    alone = Scenario.from_mapping({**BASE, "name": "f_uav1", "seed": 3})
    assert f.vehicle("/uav1").to_mapping() == alone.to_mapping()


@pytest.mark.parametrize("sections,match", [
    ({"uav1": {}, "/uav1": {}}, "vehicles 'uav1' and '/uav1' have the same namespace /uav1"),
    ({"uav1": {}, "uav2": None}, "fleet.uav2: the vehicle's section is missing"),
    ({"uav1": [1]}, "fleet.uav1: a vehicle's section must be a mapping"),
    ({"uav 1": {}}, "vehicle name 'uav 1' is not one ROS name token"),
    ({"a/b": {}}, "is not one ROS name token"),
    ({"2uav": {}}, "is not one ROS name token"),
    ({"uav1": {"duration": 5.0}}, "fleet.uav1: 'duration' cannot differ between vehicles"),
    ({"uav1": {"bogus": 1}}, "fleet.uav1: 'bogus' is not a scenario section"),
    ({"uav1": {"trajectory": {"radius": -1.0}}}, "fleet.uav1: radius must be >= 0"),
    ({"uav1": {}, "uav2": {"controller": {"mpc": {"Ts": 0.04}}}},
     "control period mpc.Ts 0.04 s differs from uav1's 0.02 s"),
])
def test_a_bad_fleet_is_one_clear_error(sections, match):
    with pytest.raises(ConfigError, match=match.replace(".", r"\.").replace("(", r"\(")) as exc:
        Fleet.from_mapping(fleet(**sections))
    assert "\n" not in str(exc.value)


def test_an_empty_fleet_and_a_fleet_given_to_scenario_are_errors():
    with pytest.raises(ConfigError, match="fleet must map each vehicle name"):
        Fleet.from_mapping({**BASE, "fleet": []})
    with pytest.raises(ConfigError, match="is a fleet"):
        Scenario.from_mapping(fleet(uav1={}))


def test_a_name_given_twice_in_a_fleet_file_is_refused(tmp_path):
    path = tmp_path / "twice.yaml"
    path.write_text("name: f\nfleet:\n  uav1: {}\n  uav2: {seed: 2}\n  uav1: {seed: 3}\n")
    with pytest.raises(ConfigError, match=r"line 5: key 'uav1' is given twice in one mapping "
                                          r"\(first on line 3\)"):
        load_scenario(path)
    with pytest.raises(ConfigError, match="given twice"):
        load_yaml(path)
    missing = tmp_path / "missing.yaml"
    missing.write_text("name: f\nfleet:\n  uav1: {}\n  uav2:\n")
    with pytest.raises(ConfigError, match="fleet.uav2: the vehicle's section is missing"):
        load_scenario(missing)


def test_topic_names_follow_the_vehicle_namespace():
    assert topics_in("/uav2")["status"] == "/uav2/mpc/status"
    assert topics_in("/uav2")["clock"] == "/clock"
    assert role_of("/uav2/mpc/status") == ("/uav2", "status")
    assert role_of("/a/b/reference_path") == ("/a/b", "reference_path")
    assert role_of("/clock") == ("", "clock") and role_of("/uav2/other") is None
    assert vehicles(["/uav2/state", "/uav1/state", "/uav1/control", "/clock"]) == [
        "/uav1", "/uav2"]
    assert namespace("uav1") == namespace("/uav1") == "/uav1"
    with pytest.raises(ValueError, match="one ROS name token"):
        namespace("a__b")
