"""The test client's reading of frames a server should not send: a clear ClientError, never a traceback."""

from __future__ import annotations

import json
import socket
import struct
import threading
import time
from typing import Any

import pytest
from websockets.sync.server import serve

from cell_view.ws_client import ClientError, FoxgloveClient


class _Socket:
    """A connection that hands out the given frames, then times out."""

    def __init__(self, frames: list[str | bytes]) -> None:
        self.frames = frames

    def recv(self, timeout: float) -> str | bytes:
        if not self.frames:
            raise TimeoutError
        return self.frames.pop(0)


def client_reading(*frames: str | bytes) -> FoxgloveClient:
    client = FoxgloveClient.__new__(FoxgloveClient)  # no server: the frames are the socket's
    client.url, client.channels, client._subscriptions, client.statuses = 'ws://test', {}, {}, []
    client._socket = _Socket(list(frames))  # type: ignore[assignment]
    return client


@pytest.mark.parametrize(('frame', 'said'), [
    ('not json at all', 'not JSON'),
    ('[1, 2]', 'not an object'),
    (bytes([0x01, 0, 0]), 'shorter than its 13-byte header'),
])
def test_a_malformed_frame_is_a_client_error_naming_it(frame: str | bytes, said: str) -> None:
    with pytest.raises(ClientError, match=said):
        client_reading(frame).next_message(timeout_s=1.0)


def test_a_wait_that_ends_empty_says_what_the_server_said_last() -> None:
    status = json.dumps({'op': 'status', 'level': 2, 'message': 'Unknown channel ID: 7'})
    client = client_reading(status)
    with pytest.raises(ClientError, match="the server last said: 'Unknown channel ID: 7'"):
        client.next_message(timeout_s=0.2)
    assert client.statuses[0]['level'] == 2


def test_a_message_of_no_subscription_is_skipped() -> None:
    frame = struct.pack('<BIQ', 0x01, 5, 123) + b'payload'
    with pytest.raises(ClientError, match='no message'):
        client_reading(frame).next_message(timeout_s=0.2)


def test_no_server_is_a_client_error_once_the_open_timeout_has_passed() -> None:
    with socket.socket() as unused:  # a port nobody listens on
        unused.bind(('127.0.0.1', 0))
        port = unused.getsockname()[1]
    began = time.monotonic()
    with pytest.raises(ClientError, match=r'no server accepted the connection in 0\.6 s'):
        FoxgloveClient(f'ws://127.0.0.1:{port}', open_timeout_s=0.6)
    assert time.monotonic() - began >= 0.6  # refused at once, and tried again until then


def test_a_server_that_starts_after_the_client_is_connected_to() -> None:
    with socket.socket() as free:
        free.bind(('127.0.0.1', 0))
        port = free.getsockname()[1]
    servers: list[Any] = []
    up = threading.Event()

    def serve_later() -> None:
        time.sleep(0.5)  # the node still starting: the first connections are refused
        with serve(lambda connection: connection.recv(), '127.0.0.1', port,
                   select_subprotocol=lambda _, offered: offered[0]) as server:
            servers.append(server)
            up.set()
            server.serve_forever()

    thread = threading.Thread(target=serve_later, daemon=True)
    thread.start()
    try:
        with FoxgloveClient(f'ws://127.0.0.1:{port}', open_timeout_s=10.0) as client:
            assert servers and client._socket.subprotocol == 'foxglove.sdk.v1'
    finally:
        up.wait(2.0)  # the server up, if the client gave up first
        for server in servers:
            server.shutdown()
        thread.join(5.0)
