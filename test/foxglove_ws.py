"""A small Foxglove WebSocket client for the viewer tests (tornado's WebSocket client), and a
reader of the one protobuf message they check (foxglove.FrameTransforms).

The protobuf reader is hand-written because the ``protobuf`` package is not in the project
environment and the Foxglove SDK only encodes its messages; it reads just the wire format's
varint, 64-bit and length-delimited fields, which is all FrameTransforms uses.
"""

from __future__ import annotations

import asyncio
import json
import struct
from pathlib import Path

from tornado.websocket import websocket_connect

SUBPROTOCOL = "foxglove.sdk.v1"
MESSAGE_DATA = 0x01   # binary opcode of a server data message


# ------------------------------------------------------------------ protobuf wire format
def _varint(buf: bytes, i: int) -> tuple[int, int]:
    shift = value = 0
    while True:
        b = buf[i]
        i += 1
        value |= (b & 0x7F) << shift
        shift += 7
        if not b & 0x80:
            return value, i


def fields(buf: bytes) -> dict[int, list]:
    """Field number -> values (int for varints, float for 64-bit, bytes for length-delimited)."""
    out: dict[int, list] = {}
    i = 0
    while i < len(buf):
        key, i = _varint(buf, i)
        number, wire = key >> 3, key & 7
        if wire == 0:
            value, i = _varint(buf, i)
        elif wire == 1:
            value, i = struct.unpack_from("<d", buf, i)[0], i + 8
        elif wire == 2:
            n, i = _varint(buf, i)
            value, i = buf[i:i + n], i + n
        elif wire == 5:
            value, i = struct.unpack_from("<f", buf, i)[0], i + 4
        else:
            raise ValueError(f"unsupported protobuf wire type {wire}")
        out.setdefault(number, []).append(value)
    return out


def _doubles(buf: bytes, n: int) -> list[float]:
    f = fields(buf)
    return [f.get(k, [0.0])[0] for k in range(1, n + 1)]   # proto3 omits zeros


def frame_transforms(payload: bytes) -> list[dict]:
    """Decode foxglove.FrameTransforms: a list of {t_ns, parent, child, translation, rotation}."""
    out = []
    for raw in fields(payload).get(1, []):
        f = fields(raw)
        ts = fields(f.get(1, [b""])[0])
        out.append({
            "t_ns": ts.get(1, [0])[0] * 1_000_000_000 + ts.get(2, [0])[0],
            "parent": f.get(2, [b""])[0].decode(), "child": f.get(3, [b""])[0].decode(),
            "translation": _doubles(f.get(4, [b""])[0], 3),
            "rotation": _doubles(f.get(5, [b""])[0], 4)})
    return out


# ------------------------------------------------------------------ client
async def connect(port: int, timeout: float = 30.0):
    """Connect to ws://127.0.0.1:<port> with the Foxglove subprotocol, retrying until it is up."""
    deadline = asyncio.get_running_loop().time() + timeout
    while True:
        try:
            return await websocket_connect(f"ws://127.0.0.1:{port}",
                                           subprotocols=[SUBPROTOCOL])
        except OSError:
            if asyncio.get_running_loop().time() > deadline:
                raise
            await asyncio.sleep(0.2)


async def subscribe(conn, topics: list[str], timeout: float = 30.0) -> dict[int, str]:
    """Wait for the topics' advertisements and subscribe; returns subscription id -> topic."""
    wanted, subs = set(topics), {}
    loop = asyncio.get_running_loop()
    deadline = loop.time() + timeout
    while wanted - set(subs.values()):
        msg = await asyncio.wait_for(conn.read_message(), max(0.1, deadline - loop.time()))
        if msg is None:
            raise ConnectionError("server closed the connection before advertising")
        if isinstance(msg, str):
            data = json.loads(msg)
            if data.get("op") == "advertise":
                new = [c for c in data["channels"] if c["topic"] in wanted]
                for c in new:
                    subs[c["id"]] = c["topic"]
                if new:
                    conn.write_message(json.dumps({"op": "subscribe", "subscriptions": [
                        {"id": c["id"], "channelId": c["id"]} for c in new]}))
    return subs


def parse_data(msg: bytes) -> tuple[int, int, bytes] | None:
    """A binary server message -> (subscription id, log time [ns], payload), or None."""
    if not isinstance(msg, bytes) or len(msg) < 13 or msg[0] != MESSAGE_DATA:
        return None
    sub, log_ns = struct.unpack_from("<IQ", msg, 1)
    return sub, log_ns, msg[13:]


def listening_sockets(pid: int) -> list[tuple[str, int]]:
    """(address, port) of every TCP socket of process ``pid`` in state LISTEN (IPv4 and IPv6)."""
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            target = str(fd.readlink())
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(int(target[8:-1]))
    out = []
    for kind in ("tcp", "tcp6"):
        for line in Path(f"/proc/net/{kind}").read_text().splitlines()[1:]:
            cols = line.split()
            if cols[3] != "0A" or int(cols[9]) not in inodes:    # 0A = LISTEN
                continue
            addr_hex, port_hex = cols[1].split(":")
            if len(addr_hex) == 8:   # IPv4, little-endian hex
                addr = ".".join(str(int(addr_hex[i:i + 2], 16)) for i in (6, 4, 2, 0))
            else:
                addr = "ipv6:" + addr_hex
            out.append((addr, int(port_hex, 16)))
    return out
