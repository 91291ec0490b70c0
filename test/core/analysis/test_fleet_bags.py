"""Bags of several vehicles, and of one vehicle outside the default namespace: analyze finds
the vehicles by their topics, reports each (or --namespace's), and never mixes their data."""

from __future__ import annotations

import json

import numpy as np
import pytest

from quad_mpc import analysis
from quad_mpc.analysis.extract import topics
from quad_mpc.bag import BagWriter, message_encoder
from quad_mpc.tools import analyze
from quad_sim.errors import ConfigError
from synthetic_runs import PATHS, REF_DT, REF_POS, STATE_NS, analytic_reference, reference_msg, stamp

OFFSETS = {"/uav1": np.array([0.1, 0.0, 0.0]), "/uav2": np.array([0.0, -0.3, 0.0])}


def write_fleet(path, offsets=OFFSETS, run_config=None):
    """Every vehicle flies the synthetic line with its own constant position error."""
    enc = {k: message_encoder(ty, PATHS) for k, (_t, ty) in topics().items()}
    with BagWriter(path, search_paths=PATHS, chunk_size=8192) as writer:
        if run_config is not None:
            writer.add_metadata("run_config", run_config)
        for ns, offset in offsets.items():
            names = topics(ns)
            for topic, type_name in names.values():
                writer.add_topic(topic, type_name)
            writer.write(names["reference"][0], enc["reference"](reference_msg(0, REF_POS,
                                                                                REF_DT)), 0)
            pos = analytic_reference(STATE_NS * 1e-9) + offset
            for ns_t, p in zip(STATE_NS, pos):
                writer.write(names["state"][0], enc["state"](
                    {"header": {"stamp": stamp(int(ns_t)), "frame_id": "world_ned"},
                     "position": {"x": p[0], "y": p[1], "z": p[2]}}), int(ns_t))
    return path


def test_every_vehicle_is_reported_and_namespace_picks_one(tmp_path, capsys):
    bag = write_fleet(tmp_path / "fleet", run_config={
        "control_period": "0.02",
        "fleet": json.dumps({"/uav1": {"vehicle": {"mass": 0.7}}, "/uav2": {}})})
    assert analysis.bag_vehicles(bag) == ["/uav1", "/uav2"]
    for ns, offset in OFFSETS.items():
        run = analysis.extract(bag, ns.strip("/"))
        assert run.source.namespace == ns
        assert all(t.startswith((ns + "/", "/clock")) for t in run.source.counts)
        rmse = analysis.evaluate(run).to_json()["tracking"]
        for i, ax in enumerate("xyz"):
            assert rmse[ax]["rmse"] == pytest.approx(abs(offset[i]), abs=1e-12)
    assert analysis.extract(bag, "/uav1").vehicle.mass == 0.7     # its fleet entry
    with pytest.raises(ConfigError, match="holds 2 vehicles .*--namespace"):
        analysis.extract(bag)

    assert analyze.main([str(bag), "--json", "--plots", str(tmp_path / "plots")]) == 0
    report = json.loads(capsys.readouterr().out)
    assert sorted(report["vehicles"]) == ["/uav1", "/uav2"]
    assert report["vehicles"]["/uav2"]["tracking"]["y"]["rmse"] == pytest.approx(0.3)
    assert report["vehicles"]["/uav2"]["bag"]["namespace"] == "/uav2"
    assert sorted(p.name for p in (tmp_path / "plots").iterdir()) == ["uav1", "uav2"]

    assert analyze.main([str(bag)]) == 0
    text = capsys.readouterr().out
    assert text.startswith("vehicle /uav1\n") and "\nvehicle /uav2\n" in text

    assert analyze.main([str(bag), "--namespace", "uav2", "--json"]) == 0
    one = json.loads(capsys.readouterr().out)
    assert one["bag"]["namespace"] == "/uav2" and "vehicles" not in one

    assert analyze.main([str(bag), "--namespace", "uav3"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (f"analyze: {bag}: no vehicle /uav3 in the bag (its vehicles: /uav1, "
                   "/uav2)")


def test_one_vehicle_in_another_namespace_is_analysed_as_the_default_one(tmp_path, capsys):
    bag = write_fleet(tmp_path / "uav2", {"/uav2": OFFSETS["/uav2"]})
    assert analyze.main([str(bag), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["bag"]["namespace"] == "/uav2"
    assert report["tracking"]["y"]["rmse"] == pytest.approx(0.3)
    assert "no /uav2/control messages" in " ".join(report["warnings"])
