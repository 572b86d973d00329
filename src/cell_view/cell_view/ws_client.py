"""A small client of Foxglove's WebSocket protocol (v1), enough to check a live view from Python.

It connects (subprotocol ``foxglove.sdk.v1`` or ``foxglove.websocket.v1``), keeps the channels the server advertises,
subscribes to topics, and decodes each message with the schema its channel advertised, as the
Foxglove app would: ``ros2msg``/CDR with mcap_ros2's decoder, ``protobuf`` with the
FileDescriptorSet the server sent, ``jsonschema``/JSON as JSON. No rclpy.

    with FoxgloveClient('ws://127.0.0.1:8765') as client:
        client.subscribe(['/view/scene'])
        message = client.next_message('/view/scene', timeout_s=10.0)

The protocol: https://github.com/foxglove/ws-protocol/blob/main/docs/spec.md
"""

from __future__ import annotations

import base64
import json
import struct
import time
from dataclasses import dataclass
from typing import Any

from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
from mcap.records import Schema as McapSchema
from mcap_ros2.decoder import DecoderFactory
from websockets.exceptions import ConnectionClosed
from websockets.sync.client import ClientConnection, connect

# The SDK's server (0.30) speaks the protocol under this name only; older servers and foxglove_bridge
# under 'foxglove.websocket.v1', also offered.
SUBPROTOCOLS = ['foxglove.sdk.v1', 'foxglove.websocket.v1']
MESSAGE_DATA = 0x01
TIME = 0x02
_HEAD = struct.Struct('<BIQ')


class ClientError(RuntimeError):
    """The server did not advertise, send or decode what was asked for in time."""


@dataclass
class ChannelInfo:
    id: int
    topic: str
    encoding: str
    schema_name: str
    schema: str
    schema_encoding: str


@dataclass
class Received:
    topic: str
    log_time_ns: int
    payload: bytes
    channel: ChannelInfo


class FoxgloveClient:
    def __init__(self, url: str, *, open_timeout_s: float = 10.0) -> None:
        self.url = url
        self._socket = self._connect(open_timeout_s)
        self.server_info: dict[str, Any] = {}
        self.channels: dict[int, ChannelInfo] = {}
        self._subscriptions: dict[int, int] = {}  # subscription id -> channel id
        self._next_id = 0
        self._decoders: dict[int, Any] = {}
        self.statuses: list[dict[str, Any]] = []  # the server's status messages (errors, warnings), in order

    def _connect(self, timeout_s: float) -> ClientConnection:
        """Connect, retrying a refused connection (a server still starting, as the app retries) until
        ``timeout_s``."""
        end = time.monotonic() + timeout_s
        while True:
            try:
                # Entered here and left in close(): websockets 17 wants its connection used as a context.
                return connect(self.url, subprotocols=SUBPROTOCOLS,  # type: ignore[arg-type]
                               open_timeout=max(end - time.monotonic(), 0.1), max_size=None).__enter__()
            except ConnectionRefusedError as error:
                if time.monotonic() >= end:
                    raise ClientError(f'{self.url}: no server accepted the connection in {timeout_s:g} s '
                                      f'({error})') from error
                time.sleep(0.2)

    def close(self) -> None:
        self._socket.__exit__(None, None, None)

    def __enter__(self) -> FoxgloveClient:
        return self

    def __exit__(self, *_: object) -> None:
        self.close()

    # -- the protocol

    def _receive(self, timeout_s: float) -> Received | None:
        """One frame: text frames update the state; a message frame is returned."""
        try:
            frame = self._socket.recv(timeout=max(timeout_s, 0.0))
        except TimeoutError:
            return None
        except ConnectionClosed as error:
            raise ClientError(f'{self.url}: the server closed the connection ({error})') from error
        if isinstance(frame, str):
            try:
                message = json.loads(frame)
            except json.JSONDecodeError as error:
                raise ClientError(f'{self.url} sent a text frame that is not JSON: {frame[:80]!r}') from error
            if not isinstance(message, dict):
                raise ClientError(f'{self.url} sent a JSON {type(message).__name__}, not an object: {frame[:80]!r}')
            self._on_text(message)
            return None
        if frame and frame[0] == MESSAGE_DATA:
            if len(frame) < _HEAD.size:
                raise ClientError(f'{self.url} sent a message frame of {len(frame)} bytes, shorter than its '
                                  f'{_HEAD.size}-byte header')
            _, subscription, log_time = _HEAD.unpack_from(frame)
            channel = self.channels.get(self._subscriptions.get(subscription, -1))
            if channel is None:
                return None
            return Received(channel.topic, log_time, bytes(frame[_HEAD.size:]), channel)
        return None

    def _on_text(self, message: dict[str, Any]) -> None:
        op = message.get('op')
        if op == 'serverInfo':
            self.server_info = message
        elif op == 'advertise':
            for c in message['channels']:
                self.channels[int(c['id'])] = ChannelInfo(int(c['id']), c['topic'], c['encoding'],
                                                          c.get('schemaName', ''), c.get('schema', ''),
                                                          c.get('schemaEncoding', ''))
        elif op == 'unadvertise':
            for channel_id in message['channelIds']:
                self.channels.pop(int(channel_id), None)
        elif op == 'status':
            self.statuses.append(message)

    def _said(self) -> str:
        """The server's last status, for an error that says why nothing came."""
        return f'; the server last said: {self.statuses[-1].get("message")!r}' if self.statuses else ''

    def channel(self, topic: str, timeout_s: float = 10.0) -> ChannelInfo:
        """The channel of ``topic``, waiting for the server to advertise it."""
        end = time.monotonic() + timeout_s
        while True:
            for channel in self.channels.values():
                if channel.topic == topic:
                    return channel
            if time.monotonic() >= end:
                raise ClientError(f'{self.url} advertised no channel {topic} in {timeout_s:g} s '
                                  f'(it has {sorted(c.topic for c in self.channels.values())}){self._said()}')
            self._receive(min(0.5, end - time.monotonic()))

    def subscribe(self, topics: list[str], timeout_s: float = 10.0) -> None:
        subscriptions = []
        for topic in topics:
            channel = self.channel(topic, timeout_s)
            self._subscriptions[self._next_id] = channel.id
            subscriptions.append({'id': self._next_id, 'channelId': channel.id})
            self._next_id += 1
        self._socket.send(json.dumps({'op': 'subscribe', 'subscriptions': subscriptions}))

    def next_message(self, topic: str | None = None, timeout_s: float = 10.0) -> Received:
        """The next message of ``topic`` (subscribed first), or of any subscribed topic."""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            received = self._receive(end - time.monotonic())
            if received is not None and (topic is None or received.topic == topic):
                return received
        raise ClientError(f'no message on {topic or "any subscribed topic"} within {timeout_s:g} s{self._said()}')

    # -- decoding, by the advertised schema

    def decode(self, received: Received) -> Any:
        channel = received.channel
        if channel.encoding == 'json':
            return json.loads(received.payload)
        if channel.id not in self._decoders:
            self._decoders[channel.id] = _decoder(channel)
        return self._decoders[channel.id](received.payload)


def protobuf_decoder(schema_name: str, descriptor_set: bytes) -> Any:
    """A protobuf message's ``FromString``, from its schema: a serialized FileDescriptorSet."""
    files = descriptor_pb2.FileDescriptorSet.FromString(descriptor_set)
    pool = descriptor_pool.DescriptorPool()
    for file in files.file:
        pool.Add(file)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema_name)).FromString


def _decoder(channel: ChannelInfo) -> Any:
    if channel.encoding == 'cdr' and channel.schema_encoding == 'ros2msg':
        schema = McapSchema(id=channel.id, name=channel.schema_name, encoding='ros2msg', data=channel.schema.encode())
        decoder = DecoderFactory().decoder_for('cdr', schema)
        if decoder is None:
            raise ClientError(f'{channel.topic}: mcap_ros2 cannot decode {channel.schema_name}')
        return decoder
    if channel.encoding == 'protobuf' and channel.schema_encoding == 'protobuf':
        # A binary schema travels in base64.
        return protobuf_decoder(channel.schema_name, base64.b64decode(channel.schema))
    raise ClientError(f'{channel.topic}: no decoder for encoding {channel.encoding!r} '
                      f'with schema encoding {channel.schema_encoding!r}')
