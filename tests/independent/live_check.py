"""An independent client of acquire's live view: connects as Foxglove does (the
foxglove.websocket.v1 subprotocol, over the `websockets` package), subscribes to the
given topics, checks every message against the schema its channel advertises (and the
advertised Foxglove schemas against the published files), and prints what it received as
JSON: {"topics": {topic: count}, "messages": [{"topic", "log_ns", "payload"}]}.

usage: live_check.py URL SCHEMA_DIR NEED TIMEOUT_S TOPIC...
"""

import asyncio
import json
import pathlib
import struct
import sys
import time

import jsonschema
import websockets

SUBPROTOCOL = "foxglove.websocket.v1"


async def connect(url, deadline):
    """Connects, retrying until the server listens (it starts with the run)."""
    while True:
        try:
            return await websockets.connect(url, subprotocols=[SUBPROTOCOL], max_size=1 << 24)
        except (OSError, websockets.exceptions.WebSocketException):
            if time.monotonic() > deadline:
                raise
            await asyncio.sleep(0.05)


def validator(channel, schema_dir):
    schema = json.loads(channel["schema"])
    name = channel["schemaName"]
    if name.startswith("foxglove."):
        published = json.loads((schema_dir / (name.split(".", 1)[1] + ".json")).read_text())
        assert schema == published, f"{channel['topic']}: not Foxglove's published {name}"
    cls = jsonschema.validators.validator_for(schema)
    cls.check_schema(schema)
    return cls(schema)


async def main(url, schema_dir, need, timeout_s, topics):
    deadline = time.monotonic() + timeout_s
    ws = await connect(url, deadline)
    assert ws.subprotocol == SUBPROTOCOL, ws.subprotocol
    info = json.loads(await ws.recv())
    assert info["op"] == "serverInfo", info
    advertised = json.loads(await ws.recv())
    assert advertised["op"] == "advertise", advertised
    by_topic = {c["topic"]: c for c in advertised["channels"]}
    for c in advertised["channels"]:
        assert c["encoding"] == "json" and c["schemaEncoding"] == "jsonschema", c
    subs = {i: by_topic[t] for i, t in enumerate(topics)}
    checks = {i: validator(c, schema_dir) for i, c in subs.items()}
    await ws.send(json.dumps({
        "op": "subscribe",
        "subscriptions": [{"id": i, "channelId": c["id"]} for i, c in subs.items()],
    }))
    counts = {t: 0 for t in topics}
    messages = []
    while min(counts.values()) < need:
        left = deadline - time.monotonic()
        if left <= 0:
            break
        try:
            frame = await asyncio.wait_for(ws.recv(), left)
        except (asyncio.TimeoutError, websockets.exceptions.ConnectionClosed):
            break
        if isinstance(frame, str):
            raise AssertionError(f"status from the server: {frame}")
        assert frame[0] == 0x01, frame[0]
        sub, log_ns = struct.unpack_from("<IQ", frame, 1)
        payload = frame[13:].decode()
        checks[sub].validate(json.loads(payload))
        topic = subs[sub]["topic"]
        counts[topic] += 1
        messages.append({"topic": topic, "log_ns": log_ns, "payload": payload})
    await ws.close()
    print(json.dumps({"topics": counts, "messages": messages}))


if __name__ == "__main__":
    url, schema_dir, need, timeout_s = sys.argv[1], pathlib.Path(sys.argv[2]), int(sys.argv[3]), float(sys.argv[4])
    asyncio.run(main(url, schema_dir, need, timeout_s, sys.argv[5:]))
