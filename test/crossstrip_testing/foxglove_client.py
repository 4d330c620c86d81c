"""
A Foxglove WebSocket viewer of the tests' own, written from the protocol's spec.

It speaks the protocol (foxglove/ws-protocol: ``serverInfo``, ``advertise`` and ``subscribe`` as
JSON text frames; ``messageData`` as binary frames of opcode 0x01, a 4-byte subscription id, an
8-byte receive time in ns, the payload) with the ``websockets`` library, not with foxglove-sdk:
what live_view serves is judged by a reader that shares no code with it. The subprotocol is
offered by both its names (``foxglove.websocket.v1`` and its successor ``foxglove.sdk.v1``).
"""

import asyncio
import json
import struct
import time

SUBPROTOCOLS = ['foxglove.websocket.v1', 'foxglove.sdk.v1']
MESSAGE_DATA = 0x01


def _nothing_seen():
    return {'server_info': None, 'channels': {}, 'messages': {}, 'subprotocol': None}


async def _view(url, topics, seconds, until, seen):
    import websockets

    async with websockets.connect(url, subprotocols=SUBPROTOCOLS, max_size=None) as socket:
        seen['subprotocol'] = socket.subprotocol
        subscribed = {}                 # subscription id -> topic
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            try:
                frame = await asyncio.wait_for(socket.recv(), deadline - time.monotonic())
            except asyncio.TimeoutError:
                break
            if isinstance(frame, bytes):
                assert frame[0] == MESSAGE_DATA, f'binary opcode {frame[0]}'
                subscription, stamp = struct.unpack_from('<IQ', frame, 1)
                seen['messages'].setdefault(subscribed[subscription], []).append(
                    (stamp, frame[13:]))
            else:
                await _answer(socket, json.loads(frame), seen, topics, subscribed)
            if until is not None and until(seen):
                break
    return seen


async def _answer(socket, message, seen, topics, subscribed):
    """Take a JSON message: keep the server's info, subscribe to the wanted channels."""
    if message['op'] == 'serverInfo':
        seen['server_info'] = message
    elif message['op'] == 'advertise':
        wanted = []
        for channel in message['channels']:
            seen['channels'][channel['topic']] = channel
            if channel['topic'] in topics:
                subscription = len(subscribed) + 1
                subscribed[subscription] = channel['topic']
                wanted.append({'id': subscription, 'channelId': channel['id']})
        if wanted:
            await socket.send(json.dumps({'op': 'subscribe', 'subscriptions': wanted}))


def view(url, topics, seconds, until=None):
    """
    Connect to ``url``, subscribe to ``topics`` as advertised; collect for up to ``seconds``.

    Returns a dict: ``server_info`` (its JSON), ``channels`` (topic -> advertised channel),
    ``messages`` (topic -> [(receive time ns, CDR bytes)]) and the ``subprotocol`` agreed.
    ``until(seen)``, asked after every frame, ends the collection once it returns True.
    """
    return asyncio.run(_view(url, set(topics), seconds, until, _nothing_seen()))


def main(argv=None):
    """
    ``python -m crossstrip_testing.foxglove_client URL SECONDS``: view all, print counts.

    Until SECONDS or SIGINT; the counts per topic as one JSON line.
    """
    import sys

    url, seconds = (argv or sys.argv[1:])[:2]
    seen = _nothing_seen()
    try:
        asyncio.run(_view(url, _ALL, float(seconds), None, seen))
    except KeyboardInterrupt:           # the end the caller chose (SIGINT): say what came
        pass
    print(json.dumps({topic: len(got) for topic, got in seen['messages'].items()}), flush=True)
    return 0


class _Everything:
    """A set that holds every topic: the viewer subscribes to all it is offered."""

    def __contains__(self, topic):
        return True


_ALL = _Everything()


if __name__ == '__main__':
    main()
