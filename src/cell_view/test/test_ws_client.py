"""The test client's reading of frames a server should not send: a clear ClientError, never a traceback."""

from __future__ import annotations

import json
import struct

import pytest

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
