"""
The robot's topics on a Foxglove WebSocket server, as foxglove_bridge serves a ROS graph.

Each topic is a channel of message encoding ``cdr`` whose schema is its type's complete
``ros2msg`` definition (:mod:`crossstrip_ros.recording.definitions`, what rosbag2 stores and
Foxglove decodes with), so a viewer needs no ROS install. Messages are passed on as they came,
serialized (nothing is decoded here), stamped with their receive time, and only while a viewer
subscribes. A viewer that subscribes to a latched topic (``backbone``, ``tip_pose``,
``driver_state`` ...) gets its last message at once, as a late ROS subscriber would: a state
that changes seldom (the backbone of a robot at rest) shows when the viewer connects, not at
its next publication.

The server is foxglove-sdk's (MIT). Its messages are those of the Foxglove WebSocket
protocol's spec (``foxglove.websocket.v1``), but 0.30.3 agrees only the subprotocol name
``foxglove.sdk.v1`` (measured: a client offering only the old name is refused, HTTP 400), so a
viewer must offer that name (doc/recording.md).
"""

import threading

from crossstrip_ros.recording.definitions import message_definition

SERVER_NAME = 'crossstrip_ros live_view'


class LiveViewError(OSError):
    """The server could not start (the message says where it tried to listen, and why)."""


class LiveView:
    """A Foxglove WebSocket server of serialized ROS 2 messages (``with`` stops it)."""

    def __init__(self, host='127.0.0.1', port=8765):
        import foxglove
        from foxglove.websocket import ServerListener

        view = self

        class _Replay(ServerListener):
            def on_subscribe(self, client, channel):
                view._replay(channel.id)

        self._foxglove = foxglove
        self._context = foxglove.Context()
        self._channels = {}          # topic -> foxglove.Channel
        self._topics = {}            # channel id -> topic
        self._latched = {}           # latched topic -> its last (data, log time) or None
        # One at a time: a replay and a new message of the same topic (a viewer never gets
        # the older one after the newer).
        self._lock = threading.Lock()
        self.counts = {}             # topic -> messages passed on to viewers
        try:
            self._server = foxglove.start_server(
                name=SERVER_NAME, host=host, port=port, context=self._context,
                server_listener=_Replay())
        except Exception as error:          # the SDK raises its own for a port in use
            raise LiveViewError(f'cannot listen on {host}:{port}: {error}') from error
        self.host, self.port = host, self._server.port

    @property
    def url(self):
        """Return the address a viewer connects to (ws://host:port)."""
        return f'ws://{self.host}:{self.port}'

    def add_topic(self, topic, type_name, latched=False):
        """Advertise ``topic`` (a resolved name) of ``type_name`` ('pkg/msg/Type')."""
        schema = self._foxglove.Schema(name=type_name, encoding='ros2msg',
                                       data=message_definition(type_name).encode())
        channel = self._foxglove.Channel(topic, schema=schema, message_encoding='cdr',
                                         context=self._context)
        self._channels[topic] = channel
        self._topics[channel.id()] = topic
        self.counts[topic] = 0
        if latched:
            self._latched[topic] = None

    def log(self, topic, data, log_time):
        """Pass one serialized message of ``topic`` on to the viewers subscribed; time in ns."""
        channel = self._channels[topic]
        if topic in self._latched:
            with self._lock:
                self._latched[topic] = (data, log_time)
                if channel.has_sinks():
                    self._send(topic, channel, data, log_time)
        elif channel.has_sinks():
            self._send(topic, channel, data, log_time)

    def _send(self, topic, channel, data, log_time):
        channel.log(bytes(data), log_time=log_time)
        self.counts[topic] += 1

    def _replay(self, channel_id):
        topic = self._topics.get(channel_id)
        if topic not in self._latched:
            return
        with self._lock:
            last = self._latched[topic]
            if last is not None:
                self._send(topic, self._channels[topic], *last)

    def close(self):
        """Stop the server (viewers are disconnected) and close the channels."""
        self._server.stop()
        for channel in self._channels.values():
            channel.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
