"""Damaged bags: truncation, bit flips, absurd lengths, a killed writer, recovery.

Contract: BagReader raises nothing but BagError; a damaged bag is read up to its last intact
record with ``truncated=True``; ``analyze`` refuses it with exit 2 and one line saying how much
is readable, and with ``--readable-part`` exits 0 (partial result, warning on stderr) or 2
(one-line error), never with a traceback, never hanging.
"""

from __future__ import annotations

import contextlib
import io
import os
import random
import shutil
import signal
import struct
import subprocess
import sys
import textwrap
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from quad_mpc import analysis
from quad_mpc.bag import BagError, BagReader, BagWriter, message_encoder, recover
from quad_mpc.tools import analyze
from quad_mpc.bag.scan import top_level_records as top_records

REPO = Path(__file__).resolve().parents[3]
PATHS = [str(REPO), sys.prefix]
NS = 1_000_000_000
STEPS = 40          # control steps in the synthetic run
HANG_LIMIT_S = 20   # a case taking longer than this is a hang (normal: milliseconds)


class Hang(BaseException):
    """Raised by the watchdog; BaseException so that no `except Exception` swallows it."""


@contextlib.contextmanager
def watchdog(seconds: float = HANG_LIMIT_S):
    def fire(signum, frame):
        raise Hang(f"no result after {seconds} s")

    old = signal.signal(signal.SIGALRM, fire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def stamp(ns: int) -> dict:
    return {"sec": ns // NS, "nanosec": ns % NS}


def write_run(directory: Path, compression: str = "zstd", close: bool = True,
              steps: int = STEPS) -> BagWriter:
    enc = {key: message_encoder(type_name, PATHS)
           for key, (_topic, type_name) in analysis.TOPICS.items()}
    writer = BagWriter(directory, compression=compression, chunk_size=512, search_paths=PATHS)
    for topic, type_name in analysis.TOPICS.values():
        writer.add_topic(topic, type_name)
    writer.add_metadata("run_config", {"scenario": "corruption", "seed": "1"})
    grid = np.arange(11) * 0.5
    writer.write("/quad/reference", enc["reference"](
        {"start_time": stamp(0), "revision": 1, "t0": 0.0, "dt": 0.5, "x": grid,
         "y": 0 * grid, "z": -1 - 0 * grid, "yaw": 0 * grid}), 1)
    for k in range(steps):
        ns = k * 20_000_000
        writer.write("/quad/state", enc["state"](
            {"header": {"stamp": stamp(ns)},
             "position": {"x": 0.05 * k + 0.01, "y": 0.0, "z": -1.0}}), ns + 2)
        writer.write("/quad/control", enc["control"](
            {"header": {"stamp": stamp(ns)}, "u1": 6.4, "u2": 0.1 * k}), ns + 3)
        writer.write("/quad/mpc/status", enc["status"](
            {"header": {"stamp": stamp(ns)}, "solver_status": "solved",
             "solve_time": 1e-3}), ns + 4)
    if close:
        writer.close()
    return writer


@pytest.fixture(scope="module")
def clean(tmp_path_factory) -> bytes:
    directory = tmp_path_factory.mktemp("clean") / "run"
    write_run(directory)
    return (directory / "run_0.mcap").read_bytes()


def check_reader(path: Path) -> BagReader | None:
    """Read everything; returns the reader or None for a BagError (the only allowed error)."""
    with watchdog():
        try:
            reader = BagReader(path)
            for message in reader.messages():
                _ = message.decoded
            return reader
        except BagError as exc:
            assert "\n" not in str(exc)
            return None


def run_analyze(*args: str) -> tuple[int, str]:
    err, out = io.StringIO(), io.StringIO()
    with watchdog(), contextlib.redirect_stderr(err), contextlib.redirect_stdout(out):
        code = analyze.main([*args, "--json"])
    text = err.getvalue()
    assert "Traceback" not in text
    return code, text


def check_analyze(path: Path) -> int:
    """analyze of a damaged bag: refused in one line; with --readable-part 0 or 2."""
    code, text = run_analyze(str(path))
    assert code == 2 and len(text.strip().splitlines()) == 1, text
    assert text.startswith("analyze: ")
    if "damaged or truncated" in text:
        assert "readable: " in text and "--readable-part" in text
    code, text = run_analyze(str(path), "--readable-part")
    assert code in (0, 2), text
    if code == 2:     # nothing to analyse in the readable part: the warning, then one line
        lines = text.strip().splitlines()
        assert len(lines) <= 2 and all(line.startswith("analyze: ") for line in lines)
    else:
        assert "warning: bag is damaged" in text and "readable: " in text
    return code


def test_clean_bag_reads_completely(clean, tmp_path):
    path = tmp_path / "clean.mcap"
    path.write_bytes(clean)
    reader = check_reader(path)
    assert reader is not None and not reader.truncated and reader.warnings == []
    assert reader.counts["/quad/state"] == STEPS
    assert len(top_records(clean)) > 40  # many chunks: the cuts below land everywhere


def test_truncation_at_every_record_boundary_and_random_offsets(clean, tmp_path):
    path = tmp_path / "cut.mcap"
    bounds = {0, 1, 7, 8, len(clean) - 1, len(clean) - 8}
    for offset, _opcode, _length in top_records(clean):
        bounds.update({offset, offset + 1, offset + 9, offset + 10})
    rng = random.Random(20260101)
    bounds.update(rng.randrange(len(clean)) for _ in range(60))
    previous = -1
    partial = 0
    for cut in sorted(b for b in bounds if 0 <= b < len(clean)):
        path.write_bytes(clean[:cut])
        reader = check_reader(path)
        if cut < 8:
            assert reader is None  # empty or shorter than the magic
            continue
        assert reader is not None and reader.truncated and reader.warnings
        # never more messages than a longer cut, and cuts only lose messages at the end
        assert reader.message_count >= previous or previous == -1 or cut < 8
        previous = reader.message_count
        partial += 1
    assert partial > 100
    # analyze on a subset of the cuts (every record boundary is covered by the reader)
    codes = set()
    for cut in sorted(bounds)[::3]:
        path.write_bytes(clean[:cut])
        codes.add(check_analyze(path))
    assert codes == {0, 2}  # early cuts: nothing to analyse; later ones: partial results


def test_a_bag_cut_in_half_is_refused_saying_how_much_is_readable(tmp_path):
    """A 40-step run's bag directory with its .mcap cut to half: analyze exits 2 naming the
    readable messages against metadata.yaml's; --readable-part reports the part."""
    directory = tmp_path / "run"
    write_run(directory, close=True)
    (mcap,) = directory.glob("*.mcap")
    data = mcap.read_bytes()
    mcap.write_bytes(data[:len(data) // 2])
    code, text = run_analyze(str(directory))
    assert code == 2 and "damaged or truncated" in text, text
    listed = BagReader(directory)._listed_in_metadata()
    assert listed is not None and f"of {listed[0]:,} messages" in text, text
    code, text = run_analyze(str(directory), "--readable-part")
    assert code == 0 and "using the readable part" in text, text


def test_random_byte_flips_are_detected(clean, tmp_path):
    path = tmp_path / "flip.mcap"
    rng = random.Random(7)
    outcomes = {"error": 0, "partial": 0}
    for case in range(200):
        data = bytearray(clean)
        for _ in range(1 + case % 3):
            data[rng.randrange(len(data))] ^= 1 << rng.randrange(8)
        path.write_bytes(bytes(data))
        reader = check_reader(path)
        if reader is None:
            outcomes["error"] += 1
        else:
            # CRCs cover chunks, the data section and the summary: every flip is noticed
            assert reader.truncated and reader.warnings
            outcomes["partial"] += 1
        if case % 10 == 0:
            check_analyze(path)
    assert outcomes["partial"] > 150


def patched(data: bytes, offset: int, fmt: str, value: int) -> bytes:
    out = bytearray(data)
    struct.pack_into(fmt, out, offset, value)
    return bytes(out)


def test_absurd_lengths_neither_allocate_nor_hang(clean, tmp_path):
    recs = top_records(clean)
    chunk = next(r for r in recs if r[1] == 0x06)[0]
    metadata = next(r for r in recs if r[1] == 0x0C)[0]
    cases = {
        "record length 2^64-1": patched(clean, chunk + 1, "<Q", 2**64 - 1),
        "record length 2^40": patched(clean, chunk + 1, "<Q", 2**40),
        "chunk uncompressed size 2^62": patched(clean, chunk + 9 + 16, "<Q", 2**62),
        "chunk uncompressed size 900 MiB": patched(clean, chunk + 9 + 16, "<Q", 900 << 20),
        "compression string length": patched(clean, chunk + 9 + 28, "<I", 2**32 - 1),
        "metadata name length": patched(clean, metadata + 9, "<I", 2**32 - 16),
        "metadata map length": patched(clean, metadata + 9 + 4 + len("run_config"), "<I",
                                       2**31),
        # the footer (last record, 9 + 20 bytes before the closing magic) -> summary offset
        "footer summary start 2^63": patched(clean, len(clean) - 8 - 29 + 9, "<Q", 2**63),
    }
    # a chunk without CRC whose inner message claims 2^60 bytes
    inner = struct.pack("<BQ", 0x05, 2**60) + b"\x01\x00" + bytes(20)
    body = (struct.pack("<QQQI", 0, 0, len(inner), 0) + struct.pack("<I", 0)
            + struct.pack("<Q", len(inner)) + inner)
    rogue = struct.pack("<BQ", 0x06, len(body)) + body
    cases["inner message length 2^60"] = clean[:chunk] + rogue + clean[chunk:]
    path = tmp_path / "huge.mcap"
    for name, data in cases.items():
        path.write_bytes(data)
        tracemalloc.start()
        try:
            reader = check_reader(path)
            _current, peak = tracemalloc.get_traced_memory()
        finally:
            tracemalloc.stop()
        assert peak < 64 << 20, f"{name}: {peak} bytes allocated"
        assert reader is not None and reader.truncated, name
        assert any("corrupted" in w or "remain" in w for w in reader.warnings), (name,
                                                                                 reader.warnings)
        if name.startswith("footer"):  # only the summary is damaged: every message is there
            assert reader.counts["/quad/state"] == STEPS
        check_analyze(path)


def test_killed_writer_is_readable_up_to_the_last_complete_chunk(tmp_path):
    directory = tmp_path / "live"
    writer = write_run(directory, close=False)
    writer.flush()
    flushed = writer.counts
    snapshot = tmp_path / "after_flush"
    shutil.copytree(directory, snapshot)  # what a SIGKILL right now would leave
    enc = message_encoder("quad_msgs/msg/QuadState", PATHS)
    for k in range(STEPS, STEPS + 5):  # not flushed: stays in the open chunk
        writer.write("/quad/state", enc({"header": {"stamp": stamp(k * 20_000_000)}}), k)
    unflushed = tmp_path / "unflushed"
    shutil.copytree(directory, unflushed)
    writer.close()

    for path in (snapshot, unflushed):
        assert not (path / "metadata.yaml").exists()
        reader = check_reader(path)
        assert reader is not None and reader.truncated
        assert any("without a footer" in w for w in reader.warnings), reader.warnings
        assert reader.counts == flushed
        assert reader.metadata["run_config"]["scenario"] == "corruption"
    # analyze completes a killed recorder's bag in place (on a copy: the cut below needs it
    # unclosed) and says so
    analyzed = tmp_path / "analyzed"
    shutil.copytree(snapshot, analyzed)
    err = io.StringIO()
    with watchdog(), contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        assert analyze.main([str(analyzed), "--json"]) == 0
    assert "reindexed in place" in err.getvalue() and "Traceback" not in err.getvalue()
    fixed = BagReader(analyzed)
    assert not fixed.truncated and fixed.counts == flushed
    assert (analyzed / "metadata.yaml").is_file()

    # a chunk cut in the middle of being written: everything before it survives
    mcap_file = snapshot / "live_0.mcap"
    data = mcap_file.read_bytes()
    last_chunk = [r for r in top_records(data) if r[1] == 0x06][-1][0]
    mcap_file.write_bytes(data[:last_chunk + 100])
    reader = check_reader(snapshot)
    assert reader is not None and reader.truncated
    assert 0 < reader.message_count < sum(flushed.values())


def test_real_sigkill(tmp_path):
    script = textwrap.dedent(f"""
        import sys, time
        sys.path.insert(0, {str(REPO)!r})
        from quad_mpc.bag import BagWriter, message_encoder
        paths = [{str(REPO)!r}, sys.prefix]
        enc = message_encoder("quad_msgs/msg/QuadState", paths)
        w = BagWriter({str(tmp_path / "killed")!r}, chunk_size=1 << 20, search_paths=paths)
        w.add_topic("/quad/state", "quad_msgs/msg/QuadState")
        for k in range(500):
            w.write("/quad/state", enc({{"position": {{"x": float(k)}}}}), k + 1)
        w.flush()
        for k in range(500, 520):
            w.write("/quad/state", enc({{"position": {{"x": float(k)}}}}), k + 1)
        print("ready", flush=True)
        time.sleep(60)
    """)
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "ready"
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    reader = check_reader(tmp_path / "killed")
    assert reader is not None and reader.truncated and reader.counts == {"/quad/state": 500}
    xs = [m.decoded.position.x for m in reader.messages()]
    assert xs == [float(k) for k in range(500)]


def test_recover_rewrites_a_complete_bag(tmp_path):
    directory = tmp_path / "live"
    writer = write_run(directory, close=False)
    writer.flush()
    flushed = writer.counts
    shutil.copytree(directory, tmp_path / "crashed")
    writer.close()

    summary = recover(tmp_path / "crashed", tmp_path / "fixed")
    assert summary["truncated"] and summary["messages"] == sum(flushed.values())
    assert summary["counts"] == flushed
    fixed = BagReader(tmp_path / "fixed")
    assert not fixed.truncated and fixed.warnings == [] and fixed.counts == flushed
    assert fixed.metadata["run_config"] == {"scenario": "corruption", "seed": "1"}
    assert (tmp_path / "fixed" / "metadata.yaml").exists()
    original = BagReader(directory)
    assert fixed.definitions == original.definitions
    assert [m.data for m in fixed.messages()] == [m.data for m in original.messages()][
        :fixed.message_count]

    from mcap.reader import make_reader
    from rosbags.rosbag2 import Reader

    with open(tmp_path / "fixed" / "fixed_0.mcap", "rb") as f:
        assert sum(1 for _ in make_reader(f, validate_crcs=True).iter_messages()) == \
            sum(flushed.values())
    with Reader(tmp_path / "fixed") as reader:
        assert reader.message_count == sum(flushed.values())
    assert analyze.main([str(tmp_path / "fixed"), "--json"]) == 0

    with pytest.raises(BagError):
        recover(tmp_path / "nothing-here", tmp_path / "fixed2")
    # the same from the command line
    from quad_mpc import bag

    assert bag.main(["recover", str(tmp_path / "crashed"), str(tmp_path / "fixed3")]) == 0
    assert BagReader(tmp_path / "fixed3").counts == flushed
    assert bag.main(["info", str(tmp_path / "nothing-here")]) == 2
