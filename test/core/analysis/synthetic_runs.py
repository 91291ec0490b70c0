"""Synthetic bags with hand-computable figures for the tests of quad_mpc.analysis."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from quad_mpc import analysis
from quad_mpc.bag import BagWriter, message_encoder

REPO = Path(__file__).resolve().parents[3]
PATHS = [str(REPO), sys.prefix]
NS = 1_000_000_000
DT_NS = 10_000_000  # state period 10 ms
OFFSET = np.array([0.1, -0.2, 0.3])  # constant position error [m]


def stamp(ns: int) -> dict:
    return {"sec": ns // NS, "nanosec": ns % NS}


def reference_msg(revision: int, positions: np.ndarray, dt: float, start_ns: int = 0,
                  effective: float = 0.0, t0: float = 0.0, name: str = "line") -> dict:
    return {"header": {"stamp": stamp(start_ns), "frame_id": "world_ned"},
            "start_time": stamp(start_ns), "revision": revision, "effective_time": effective,
            "name": name, "t0": t0, "dt": dt,
            "x": positions[:, 0], "y": positions[:, 1], "z": positions[:, 2],
            "yaw": np.zeros(len(positions))}


def write_run(path: Path, state_ns: np.ndarray, positions: np.ndarray, references: list[dict],
              controls: list[tuple[int, list[float]]] = (), statuses: list[dict] = (),
              run_config: dict | None = None) -> Path:
    enc = {key: message_encoder(type_name, PATHS)
           for key, (_topic, type_name) in analysis.TOPICS.items()}
    with BagWriter(path, search_paths=PATHS, chunk_size=8192) as writer:
        for topic, type_name in analysis.TOPICS.values():
            writer.add_topic(topic, type_name)
        if run_config is not None:
            writer.add_metadata("run_config", run_config)
        log = 1_000 * NS  # wall clock of the recording, unrelated to the stamps
        for ref in references:
            writer.write("/quad/reference", enc["reference"](ref), log)
        for ns, p in zip(state_ns, positions, strict=True):
            writer.write("/quad/state", enc["state"](
                {"header": {"stamp": stamp(int(ns)), "frame_id": "world_ned"},
                 "position": {"x": p[0], "y": p[1], "z": p[2]}}), log + int(ns))
        for ns, u in controls:
            writer.write("/quad/control", enc["control"](
                {"header": {"stamp": stamp(ns)}, "u1": u[0], "u2": u[1], "u3": u[2],
                 "u4": u[3]}), log + ns + 1)
        for status in statuses:
            writer.write("/quad/mpc/status", enc["status"](status),
                         log + status["header"]["stamp"]["sec"] * NS
                         + status["header"]["stamp"]["nanosec"] + 2)
    return path


# A line x = 0.5 tau for tau in [0, 10] s (10 Hz grid), then held; y = 0; z = -4.
REF_DT = 0.1
REF_TAU = np.arange(101) * REF_DT
REF_POS = np.column_stack([0.5 * REF_TAU, np.zeros(101), np.full(101, -4.0)])
STATE_NS = np.arange(1200) * DT_NS  # 0 .. 11.99 s: the last 2 s after the end of the line


def analytic_reference(t: np.ndarray) -> np.ndarray:
    return np.column_stack([0.5 * np.clip(t, 0.0, 10.0), np.zeros(t.size),
                            np.full(t.size, -4.0)])
