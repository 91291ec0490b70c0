"""Ctrl-C (SIGINT) and SIGTERM to ``reproduce`` at random moments: every child stopped, every
bag closed, the right exit code.

Each attempt runs ``reproduce --scenario step.yaml --quick --no-check`` (one short run through
the ROS graph: four node processes, a bag, its analysis, the report) and signals it at a random
moment between its start and its expected end, so the signal lands while the nodes start, while
the run flies, during the analysis or while the report is written. Afterwards:

- orphans: processes still alive that carry the attempt's tag in their environment (every child
  inherits it), checked right after ``reproduce`` has exited;
- unclosed bags: bag directories under the output folder with an MCAP file but without
  ``metadata.yaml``, or whose MCAP file has no footer (BagReader ``truncated``);
- the exit code: 130 for SIGINT, 143 for SIGTERM (``-2``/``-15``, death by the signal itself,
  only if it arrived while Python was still importing, before any child existed);
- the stop time: signal -> the last child gone (bound: 5 s), and signal -> ``reproduce``
  exited (it writes the report of the finished runs after its children are stopped).

:func:`early_interrupt_campaign` signals ``reproduce`` and ``replay`` in their first moments
instead: 0-0.4 s after the console-script wrapper's first line (setup.py) installed its
SIGTERM handler, while it and the application still import. There the only exit codes allowed
are 130 / 143 (no death by the signal) and never a traceback.
"""

from __future__ import annotations

import os
import random
import shutil
import signal
import subprocess
import tempfile
import time
import uuid
from pathlib import Path

from quad_mpc.bag import BagReader
from quad_mpc.ros.process import executable

from bench.faults.common import REPO

SCENARIO = REPO / "config" / "scenarios" / "step.yaml"
TAG = "QUAD_INTERRUPT_CAMPAIGN_TAG"
#: Exit codes accepted per signal (see the module docstring).
#: Placeholder in an :func:`early_attempt` command line for its output directory.
OUT = "<out>"
EXIT_CODES = {signal.SIGINT: (130, -signal.SIGINT), signal.SIGTERM: (143, -signal.SIGTERM)}


def tagged_processes(tag: str) -> list[int]:
    """PIDs of live processes whose environment holds ``TAG=tag`` (ours: same user)."""
    needle = f"{TAG}={tag}".encode()
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            env = (entry / "environ").read_bytes()
            state = (entry / "stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if needle in env.split(b"\0") and state != "Z":
            found.append(int(entry.name))
    return found


def unclosed_bags(out: Path) -> list[str]:
    """Bag directories under ``out`` that are not closed complete bags."""
    bad = []
    for mcap in out.rglob("*.mcap"):
        bag = mcap.parent
        if not (bag / "metadata.yaml").is_file():
            bad.append(f"{bag}: no metadata.yaml")
            continue
        try:
            if BagReader(bag).truncated:
                bad.append(f"{bag}: MCAP file not finished")
        except Exception as exc:  # noqa: BLE001 - the finding
            bad.append(f"{bag}: unreadable: {type(exc).__name__}")
    return bad


def signal_and_wait(p: subprocess.Popen, tag: str, sig: int, delay: float) -> dict:
    """Signal ``p`` after ``delay`` s unless it exits first; time its children (every process
    tagged ``tag`` but ``p``) until gone (bound: 5 s) and ``p`` until it exits; list and kill
    the orphans. Returns the attempt's figures."""
    result = {"signal": signal.Signals(sig).name, "delay": delay, "exited_by_itself": False}
    try:
        p.wait(delay)
        result["exited_by_itself"] = True
    except subprocess.TimeoutExpired:
        sent = time.monotonic()
        p.send_signal(sig)
        # reproduce still writes the report of the finished runs after its children are gone
        while time.monotonic() - sent < 30.0 and p.poll() is None and [
                pid for pid in tagged_processes(tag) if pid != p.pid]:
            time.sleep(0.02)
        result["children_seconds"] = time.monotonic() - sent
        try:
            p.wait(60)
        except subprocess.TimeoutExpired:
            result["hung"] = True
            p.kill()
            p.wait()
        result["stop_seconds"] = time.monotonic() - sent
    result["code"] = p.returncode
    result["orphans"] = tagged_processes(tag)
    for pid in result["orphans"]:      # clean up what the finding left behind
        try:
            os.kill(pid, signal.SIGKILL)
        except OSError:
            pass
    return result


def _catches_sigterm(pid: int) -> bool:
    """The process has a handler for SIGTERM (its SigCgt mask in /proc): the console-script
    wrapper has run its first line (Python itself installs none for SIGTERM)."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    caught = next((line.split()[1] for line in status.splitlines()
                   if line.startswith("SigCgt:")), "0")
    return bool(int(caught, 16) >> (signal.SIGTERM - 1) & 1)


def early_attempt(argv: list[str], rng: random.Random, sig: int, window: float) -> dict:
    """``argv`` (:data:`OUT` in it: a fresh output directory) signalled ``sig`` a uniform
    [0, ``window``] s after its wrapper's first line (:func:`_catches_sigterm`);
    ``result["started"]`` is False if that was not seen within 60 s."""
    tag = uuid.uuid4().hex
    env = {**os.environ, TAG: tag}
    with tempfile.TemporaryDirectory(prefix="quad_early_signal_") as work, \
            tempfile.TemporaryFile("w+") as log:
        spawned = time.monotonic()
        p = subprocess.Popen([work if a == OUT else a for a in argv], stdout=log,
                             stderr=subprocess.STDOUT, env=env, cwd=REPO)
        deadline = spawned + 60.0
        while p.poll() is None and time.monotonic() < deadline and not _catches_sigterm(p.pid):
            time.sleep(0.001)
        started = p.poll() is None and _catches_sigterm(p.pid)
        unguarded = time.monotonic() - spawned
        result = signal_and_wait(p, tag, sig, rng.uniform(0.0, window))
        result["started"], result["unguarded"] = started, unguarded
        log.seek(0)
        text = log.read()
    result["traceback"] = "Traceback" in text
    result["log_tail"] = text[-1500:]
    return result


def early_interrupt_campaign(n: int, seed: int = 11, window: float = 0.4) -> dict:
    """``n`` attempts each on ``reproduce`` and ``replay --regression`` (bags/sample), SIGINT and
    SIGTERM alternating, signalled in their first ``window`` s (:func:`early_attempt`).
    ``unguarded seconds``: spawn -> the wrapper's handlers seen (interpreter start-up, the
    window no project code can cover)."""
    from bench.faults.common import SAMPLE_BAG

    rng = random.Random(seed)
    commands = {"reproduce": [str(executable("reproduce")), "--scenario", str(SCENARIO),
                              "--quick", "--no-check", "--out", OUT],
                "replay": [str(executable("replay")), str(SAMPLE_BAG), "--regression"]}
    fig = {"attempts": 0, "signalled": 0, "finished first": 0, "not started": 0, "orphans": 0,
           "bad exit": 0, "tracebacks": 0, "over 5 s": 0, "hung": 0, "children seconds": [],
           "stop seconds": [], "unguarded seconds": [], "codes": {}, "problems": []}
    for k in range(n):
        for who, argv in commands.items():
            sig = (signal.SIGINT, signal.SIGTERM)[k % 2]
            r = early_attempt(argv, rng, sig, window)
            fig["attempts"] += 1
            fig["unguarded seconds"].append(r["unguarded"])
            problems = tally(fig, r, (128 + sig,), who)
            if not r["started"]:
                fig["not started"] += 1
                problems.append("no SIGTERM handler seen within 60 s")
            if problems:
                fig["problems"].append({"who": who, "delay": round(r["delay"], 3),
                                        "problems": problems, "log": r["log_tail"]})
    return fig


def interrupt_attempt(work: Path, rng: random.Random, sig: int, window: float) -> dict:
    """One ``reproduce`` signalled ``sig`` at a uniform moment in [0.2, ``window``] s."""
    out = work / "out"
    tag = uuid.uuid4().hex
    env = {**os.environ, TAG: tag}
    argv = [str(executable("reproduce")), "--scenario", str(SCENARIO), "--quick",
            "--no-check", "--out", str(out)]
    log = open(work / "reproduce.log", "w+")  # noqa: SIM115 - closed below
    p = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, env=env, cwd=REPO)
    result = signal_and_wait(p, tag, sig, rng.uniform(0.2, window))
    result["unclosed"] = unclosed_bags(out)
    log.seek(0)
    text = log.read()
    log.close()
    result["traceback"] = "Traceback" in text
    result["log_tail"] = text[-1500:]
    return result


def tally(fig: dict, r: dict, codes: tuple[int, ...], who: str) -> list[str]:
    """Add one attempt ``r`` (:func:`signal_and_wait` figures) to the campaign's ``fig``;
    returns its problems (``codes``: the exit codes allowed after its signal)."""
    problems = []
    if r["exited_by_itself"]:
        fig["finished first"] += 1
    else:
        fig["signalled"] += 1
        fig["stop seconds"].append(r["stop_seconds"])
        fig["children seconds"].append(r["children_seconds"])
        key = f"{r['signal']} -> {r['code']}"
        fig["codes"][key] = fig["codes"].get(key, 0) + 1
        if r["code"] not in codes:
            fig["bad exit"] += 1
            problems.append(f"exit code {r['code']} after {r['signal']}")
        if r["children_seconds"] > 5.0:
            fig["over 5 s"] += 1
            problems.append(f"children stopped in {r['children_seconds']:.2f} s")
        fig["hung"] += int(bool(r.get("hung")))
    if r["orphans"]:
        fig["orphans"] += len(r["orphans"])
        problems.append(f"{len(r['orphans'])} orphan process(es)")
    if r["traceback"]:
        fig["tracebacks"] += 1
        problems.append(f"traceback in {who}'s output")
    return problems


def interrupt_campaign(n: int, seed: int = 5, window: float = 12.0,
                       sigterm_every: int = 5) -> dict:
    """``n`` attempts; every ``sigterm_every``-th gets SIGTERM, the others SIGINT (Ctrl-C)."""
    rng = random.Random(seed)
    fig = {"attempts": 0, "signalled": 0, "finished first": 0, "orphans": 0,
           "unclosed bags": 0, "bad exit": 0, "tracebacks": 0, "over 5 s": 0, "hung": 0,
           "stop seconds": [], "children seconds": [], "codes": {}, "problems": []}
    work = Path(tempfile.mkdtemp(prefix="quad_interrupt_campaign_"))
    try:
        for k in range(n):
            sig = signal.SIGTERM if sigterm_every and k % sigterm_every == sigterm_every - 1 \
                else signal.SIGINT
            run_dir = work / f"attempt{k:03d}"
            run_dir.mkdir()
            r = interrupt_attempt(run_dir, rng, sig, window)
            fig["attempts"] += 1
            problems = tally(fig, r, EXIT_CODES[sig], "reproduce")
            if r["unclosed"]:
                fig["unclosed bags"] += len(r["unclosed"])
                problems.extend(r["unclosed"])
            if problems:
                fig["problems"].append({"attempt": k, "delay": round(r["delay"], 3),
                                        "problems": problems, "log": r["log_tail"]})
            else:
                shutil.rmtree(run_dir, ignore_errors=True)
    finally:
        if not fig["problems"]:
            shutil.rmtree(work, ignore_errors=True)
        fig["work_dir"] = str(work)
    return fig


def replay_interrupt_attempt(bag: Path, rng: random.Random, sig: int,
                             window: float = 1.0) -> dict:
    """One ``replay BAG --regression`` signalled ``sig`` a uniform [0, ``window``] s after its
    child (the fresh ``mpc_node``) appeared: while the child starts, connects or answers."""
    tag = uuid.uuid4().hex
    env = {**os.environ, TAG: tag}
    argv = [str(executable("replay")), str(bag), "--regression"]
    with tempfile.TemporaryFile("w+") as log:
        p = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, env=env, cwd=REPO)
        deadline = time.monotonic() + 60.0
        while p.poll() is None and time.monotonic() < deadline and not [
                pid for pid in tagged_processes(tag) if pid != p.pid]:
            time.sleep(0.01)
        result = signal_and_wait(p, tag, sig, rng.uniform(0.0, window))
        log.seek(0)
        text = log.read()
    result["traceback"] = "Traceback" in text
    result["log_tail"] = text[-1500:]
    return result


def replay_interrupt_campaign(n: int, bag: Path, seed: int = 7, window: float = 1.0) -> dict:
    """``n`` signalled ``replay --regression`` runs, SIGINT and SIGTERM alternating (attempts
    whose replay finished before the signal are repeated, at most ``n`` times more)."""
    rng = random.Random(seed)
    fig = {"signalled": 0, "finished first": 0, "orphans": 0, "bad exit": 0, "tracebacks": 0,
           "over 5 s": 0, "hung": 0, "children seconds": [], "stop seconds": [], "codes": {},
           "problems": []}
    while fig["signalled"] < n and fig["finished first"] <= n:
        sig = (signal.SIGINT, signal.SIGTERM)[fig["signalled"] % 2]
        r = replay_interrupt_attempt(bag, rng, sig, window)
        problems = tally(fig, r, (128 + sig,), "replay")
        if problems:
            fig["problems"].append({"delay": round(r["delay"], 3), "problems": problems,
                                    "log": r["log_tail"]})
    return fig
