"""Corrupted bags: damaged copies of ``bags/sample`` through the ``analyze`` executable."""

from __future__ import annotations

import concurrent.futures
import json
import random
import shutil
import struct
import subprocess
import tempfile
import time
from pathlib import Path

from quad_mpc.bag.scan import top_level_records as top_records
from quad_mpc.ros.process import executable

from bench.faults.common import SAMPLE_BAG


HUGE_LENGTHS = (2**64 - 1, 2**63, 2**40, 2**32 - 1, 2**31, 10**12)


def corrupted_copies(data: bytes, n: int, seed: int = 5) -> list[tuple[str, bytes]]:
    """``n`` corrupted variants: truncations at (and around) record boundaries, 1-4 byte flips,
    absurd values in record length fields and in the first length fields of each record's
    body (chunk sizes, string and map lengths), and a few whole-file oddities."""
    rng = random.Random(seed)
    recs = top_records(data)
    cases: list[tuple[str, bytes]] = [
        ("empty file", b""), ("magic only", data[:8]), ("magic twice", data[:8] * 2),
        ("garbage", bytes(rng.randrange(256) for _ in range(4096))),
        ("header only", data[:recs[1][0]]), ("no closing magic", data[:-8]),
        ("doubled", data + data), ("reversed records", data[:8] + data[8:-8][::-1] + data[-8:]),
    ]
    kinds = ["truncate", "flip", "length"]
    while len(cases) < n:
        kind = kinds[len(cases) % 3]
        offset, opcode, length = rng.choice(recs)
        if kind == "truncate":
            cut = rng.choice([offset, offset + 1, offset + 9, offset + 9 + length // 2,
                              offset + 9 + length - 1])
            cases.append((f"truncated at {cut} (record 0x{opcode:02x})", data[:cut]))
        elif kind == "flip":
            buf = bytearray(data)
            for _ in range(rng.randint(1, 4)):
                buf[rng.randrange(len(buf))] ^= 1 << rng.randrange(8)
            cases.append(("byte flips", bytes(buf)))
        else:
            buf = bytearray(data)
            value = rng.choice(HUGE_LENGTHS)
            if value & 0xFFFFFFFF == 0 and rng.random() < 0.5:
                value -= 1          # 2^63 - 1, 2^40 - 1: also absurd as a u32
            if rng.random() < 0.5 or length < 12:
                struct.pack_into("<Q", buf, offset + 1, value)
                where = "record length"
            else:
                # a u32/u64 length in the record body (e.g. a chunk's uncompressed size, a
                # compression or topic string length, a map length), at a 4-byte boundary
                inner = offset + 9 + 4 * rng.randrange(min(length, 64) // 4)
                if rng.random() < 0.5:
                    struct.pack_into("<I", buf, inner, value & 0xFFFFFFFF)
                else:
                    struct.pack_into("<Q", buf, inner, value)
                where = f"body field +{inner - offset - 9}"
            if bytes(buf) != data:      # (a value equal to the original is no corruption)
                cases.append((f"{where} of record 0x{opcode:02x} = {value}", bytes(buf)))
    return cases[:n]


def run_analyze(path: Path, timeout: float = 10.0) -> dict:
    """The ``analyze`` executable on ``path`` (its own process, ``timeout`` s cap)."""
    started = time.monotonic()
    try:
        p = subprocess.run([executable("analyze"), str(path), "--json"], capture_output=True,
                           text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return {"code": None, "hang": True, "traceback": False, "stderr": "",
                "seconds": time.monotonic() - started}
    out = {"code": p.returncode, "hang": False, "traceback": "Traceback" in p.stderr + p.stdout,
           "stderr": p.stderr[-1000:], "seconds": time.monotonic() - started,
           "warning": "warning:" in p.stderr, "json": None}
    if p.returncode == 0:
        try:
            out["json"] = bool(json.loads(p.stdout))
        except ValueError:
            out["json"] = False
    return out


def corrupt_bag_campaign(n: int, seed: int = 5, workers: int = 2, cap: float = 10.0) -> dict:
    """``n`` corrupted copies of bags/sample through ``analyze`` (``cap`` s each: longer is a
    hang)."""
    data = (SAMPLE_BAG / "sample_0.mcap").read_bytes()
    cases = corrupted_copies(data, n, seed)
    work = Path(tempfile.mkdtemp(prefix="quad_corrupt_bags_"))
    fig = {"bags": len(cases), "exit 0 (partial, warning)": 0, "exit 2 (clean error)": 0,
           "exit 0 without warning": 0, "other exit": 0, "tracebacks": 0, "hangs": 0,
           "bad json": 0, "multi-line errors": 0, "max seconds": 0.0, "failures": []}

    def one(k: int) -> tuple[str, dict]:
        name, blob = cases[k]
        path = work / f"case{k:04d}.mcap"
        path.write_bytes(blob)
        result = run_analyze(path, cap)
        path.unlink()
        return name, result

    try:
        with concurrent.futures.ThreadPoolExecutor(max_workers=workers) as pool:
            for name, r in pool.map(one, range(len(cases))):
                fig["max seconds"] = max(fig["max seconds"], r["seconds"])
                bad = None
                if r["hang"]:
                    fig["hangs"] += 1
                    bad = "hang"
                elif r["traceback"]:
                    fig["tracebacks"] += 1
                    bad = "traceback"
                elif r["code"] == 0:
                    if r["warning"]:
                        fig["exit 0 (partial, warning)"] += 1
                    else:
                        fig["exit 0 without warning"] += 1
                        bad = "exit 0 without a warning"
                    if not r["json"]:
                        fig["bad json"] += 1
                        bad = "exit 0 without a JSON report"
                elif r["code"] == 2:
                    fig["exit 2 (clean error)"] += 1
                    lines = r["stderr"].strip().splitlines()
                    if len(lines) != 1 or not lines[0].startswith("analyze: "):
                        fig["multi-line errors"] += 1
                        bad = "exit 2 with a multi-line message"
                else:
                    fig["other exit"] += 1
                    bad = f"exit code {r['code']}"
                if bad:
                    fig["failures"].append({"case": name, "why": bad,
                                            "stderr": r["stderr"][-500:]})
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return fig
