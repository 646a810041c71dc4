"""The live viewer speaks Foxglove's WebSocket protocol: a client (the `websockets` package,
loopback) is advertised the channels and receives messages.

foxglove-sdk 0.30's server negotiates the protocol as ``foxglove.sdk.v1`` (the successor of
``foxglove.websocket.v1``, same messages) and refuses the old name; the client offers both."""

from __future__ import annotations

import asyncio
import json
import struct

import websockets

from schemas.base import Header
from schemas.messages import Phase, TaskStatus
from service.bus.loopback import free_port
from service.record.config import ViewerConfig
from service.record.recorder import Recorder

SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]


async def _recv_json(ws, op: str, timeout_s: float = 10.0) -> dict:
    while True:
        frame = await asyncio.wait_for(ws.recv(), timeout_s)
        if isinstance(frame, str):
            msg = json.loads(frame)
            if msg.get("op") == op:
                return msg


async def test_a_client_is_advertised_the_channels_and_receives_messages(bus) -> None:
    pub = bus.publisher("task/status", TaskStatus)
    port = free_port()
    rec = Recorder(bus, bus.clock, ["**"], viewer=ViewerConfig(enabled=True, port=port)).start()

    async def publish() -> None:
        i = 0
        while True:
            pub.put(
                TaskStatus(
                    header=Header(stamp_ns=bus.clock.now_ns()),
                    task_id=i,
                    phase=Phase.GRASP,
                    running=True,
                )
            )
            i += 1
            await asyncio.sleep(0.05)

    publisher = asyncio.create_task(publish())
    try:
        while rec.stats()["written"] == 0:  # channels are made on a key's first message
            await asyncio.sleep(0.05)
        async with websockets.connect(
            f"ws://127.0.0.1:{rec.port}", subprotocols=SUBPROTOCOLS, open_timeout=10
        ) as ws:
            assert ws.subprotocol in SUBPROTOCOLS
            info = await _recv_json(ws, "serverInfo")
            assert info["name"] == "cableplug"
            channels = {}
            while not {"task/status", "/task/status"} <= set(channels):
                adv = await _recv_json(ws, "advertise")
                channels.update({c["topic"]: c for c in adv["channels"]})
            raw, view = channels["task/status"], channels["/task/status"]
            assert raw["encoding"] == "cableplug-msgpack"
            assert raw["schemaName"] == "cableplug.TaskStatus@1"
            assert view["encoding"] == "json" and view["schemaName"] == "cableplug.view.TaskStatus"
            sub = {"op": "subscribe", "subscriptions": [{"id": 7, "channelId": view["id"]}]}
            await ws.send(json.dumps(sub))
            while True:
                frame = await asyncio.wait_for(ws.recv(), 10)
                if isinstance(frame, bytes) and frame[0] == 0x01:
                    break
            sub_id, log_time_ns = struct.unpack_from("<IQ", frame, 1)
            body = json.loads(frame[13:])
            assert sub_id == 7 and log_time_ns > 0
            assert body["phase"] == "grasp" and body["running"] is True
    finally:
        publisher.cancel()
        rec.close()
