"""
An MCAP file of serialized ROS 2 messages, written to rosbag2's conventions.

The ``ros2`` profile; one schema per type, named ``pkg/msg/Type``, encoding ``ros2msg`` (the
complete definition, :mod:`.definitions`); one channel per topic, message encoding ``cdr``,
with the ``offered_qos_profiles`` rosbag2 records; each message with its receive time (log
time) and its publication time. Chunks are small (``CHUNK_SIZE``) and compressed, and each
goes to the operating system as it is finished, so a recording cut short (the process killed)
keeps every chunk but the one it was filling.
``close()`` writes the summary and the index.
"""

from crossstrip_ros.recording.definitions import message_definition
from mcap.writer import CompressionType, Writer

CHUNK_SIZE = 256 * 1024     # bytes: what a recording killed mid-way may lose at most
LIBRARY = 'crossstrip_ros record'


class McapRecording:
    """Write serialized messages of named types to an MCAP file (``with`` closes it)."""

    def __init__(self, path, chunk_size=CHUNK_SIZE):
        self._file = open(path, 'wb')
        self._written = 0            # bytes handed to the file (a chunk each time it grows)
        self._writer = Writer(self._file, chunk_size=chunk_size,
                              compression=CompressionType.ZSTD)
        self._writer.start(profile='ros2', library=LIBRARY)
        self._schemas = {}           # type name -> schema id
        self._channels = {}          # topic -> (channel id, type name)
        self._sequence = 0
        self.counts = {}             # topic -> messages written
        self.closed = False

    def add_topic(self, topic, type_name, offered_qos='', definition=None):
        """
        Register ``topic`` of ``type_name`` ('pkg/msg/Type'); return its channel id.

        ``definition``: the type's complete ros2msg text, for a type not installed here
        (else it is read from the installed .msg files).
        """
        if topic in self._channels:
            return self._channels[topic][0]
        if type_name not in self._schemas:
            self._schemas[type_name] = self._writer.register_schema(
                name=type_name, encoding='ros2msg',
                data=(definition or message_definition(type_name)).encode())
        channel = self._writer.register_channel(
            topic=topic, message_encoding='cdr', schema_id=self._schemas[type_name],
            metadata={'offered_qos_profiles': offered_qos})
        self._channels[topic] = (channel, type_name)
        self.counts[topic] = 0
        return channel

    def write(self, topic, data, log_time, publish_time=None):
        """Write one serialized message (bytes) of a registered topic; times in ns."""
        channel, _ = self._channels[topic]
        self._writer.add_message(channel_id=channel, log_time=log_time, data=data,
                                 publish_time=log_time if publish_time is None
                                 else publish_time, sequence=self._sequence)
        self._sequence += 1
        self.counts[topic] += 1
        if self._file.tell() != self._written:      # a chunk was finished: out to the OS
            self._file.flush()
            self._written = self._file.tell()

    def close(self):
        """Write the last chunk, the summary and the index; close the file."""
        if self.closed:
            return
        self.closed = True
        try:
            self._writer.finish()
        finally:
            self._file.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
