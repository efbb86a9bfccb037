"""A Foxglove WebSocket client, as Foxglove or Lichtblick connect (for tests and the bench): the
``foxglove.sdk.v1`` subprotocol, the server's JSON ``serverInfo`` and ``advertise``, our
``subscribe`` to every advertised channel (also those advertised later), and the binary message
data (opcode 1, uint32 subscription id, uint64 log time in ns, payload), decoded with the
protobuf schemas the server advertises (a FileDescriptorSet each, base64).

    async with FoxgloveClient(url) as client:
        await client.wait_for(lambda c: c.count("/hsi/scene") >= 3, 10, "three scenes")
        client.messages["/hsi/scene"][-1]   # (log time ns, decoded protobuf message)
"""

from __future__ import annotations

import asyncio
import base64
import json
import struct
import time

import aiohttp
from google.protobuf import descriptor_pb2, descriptor_pool, message_factory


class FoxgloveClient:
    def __init__(self, url: str, *, decode: bool = True) -> None:
        self.url = url
        self.decode = decode  # False: count and time the messages only (a bench's client)
        self.server_info: dict | None = None
        self.channels: dict[int, dict] = {}  # channel id -> its advertisement
        self.subscriptions: dict[int, int] = {}  # subscription id -> channel id
        self.messages: dict[str, list[tuple[int, object]]] = {}  # topic -> (log time, message)
        self.arrived: dict[str, list[float]] = {}  # topic -> wall time of each message
        self.bytes: dict[str, int] = {}
        self._classes: dict[int, type] = {}
        self._pool = descriptor_pool.DescriptorPool()
        self._files: set[str] = set()
        self._next_sub = 1

    async def __aenter__(self) -> "FoxgloveClient":
        self._session = aiohttp.ClientSession()
        self.ws = await self._session.ws_connect(self.url, protocols=("foxglove.sdk.v1",), max_msg_size=0)
        self._task = asyncio.create_task(self._receive(), name="foxglove-client")
        return self

    async def __aexit__(self, *exc) -> None:
        self._task.cancel()
        await asyncio.gather(self._task, return_exceptions=True)
        await self.ws.close()
        await self._session.close()

    def count(self, topic: str) -> int:
        return len(self.messages.get(topic, []))

    def latest(self, topic: str):
        return self.messages[topic][-1][1]

    def topics(self) -> set[str]:
        return {c["topic"] for c in self.channels.values()}

    async def wait_for(self, condition, timeout_s: float, what: str) -> None:
        deadline = time.monotonic() + timeout_s
        while not condition(self):
            if self._task.done():
                self._task.result()  # its error, if any
                raise AssertionError(f"the server closed the connection while waiting for {what}")
            assert time.monotonic() < deadline, f"timed out after {timeout_s:g} s waiting for {what}"
            await asyncio.sleep(0.01)

    def _message_class(self, channel: dict) -> type:
        assert channel["encoding"] == "protobuf", channel
        files = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(channel["schema"]))
        for f in files.file:
            if f.name not in self._files:
                self._pool.Add(f)
                self._files.add(f.name)
        return message_factory.GetMessageClass(self._pool.FindMessageTypeByName(channel["schemaName"]))

    async def _receive(self) -> None:
        async for msg in self.ws:
            if msg.type == aiohttp.WSMsgType.TEXT:
                o = json.loads(msg.data)
                if o["op"] == "serverInfo":
                    self.server_info = o
                elif o["op"] == "advertise":
                    subs = []
                    for ch in o["channels"]:
                        self.channels[ch["id"]] = ch
                        self._classes[ch["id"]] = self._message_class(ch)
                        subs.append({"id": self._next_sub, "channelId": ch["id"]})
                        self.subscriptions[self._next_sub] = ch["id"]
                        self._next_sub += 1
                    await self.ws.send_str(json.dumps({"op": "subscribe", "subscriptions": subs}))
            elif msg.type == aiohttp.WSMsgType.BINARY and msg.data[0] == 1:
                sub, log_time = struct.unpack_from("<IQ", msg.data, 1)
                channel = self.subscriptions[sub]
                topic = self.channels[channel]["topic"]
                decoded = self._classes[channel].FromString(msg.data[13:]) if self.decode else None
                self.messages.setdefault(topic, []).append((log_time, decoded))
                self.arrived.setdefault(topic, []).append(time.monotonic())
                self.bytes[topic] = self.bytes.get(topic, 0) + len(msg.data)
