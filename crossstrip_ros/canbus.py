"""Opening a python-can bus: shared by the driver and the simulated drives."""

import can


class BusError(Exception):
    """The CAN interface could not be opened; the message is one line for the user."""


def open_bus(interface, channel, bitrate, **options):
    """Open a python-can bus, turning every way it can fail into one BusError line."""
    try:
        return can.Bus(interface=interface, channel=channel, bitrate=bitrate, **options)
    except (can.CanError, OSError, ValueError, ImportError, NotImplementedError,
            KeyError) as error:
        raise BusError(f'cannot open CAN interface {interface!r} channel {channel!r}: '
                       f'{error}') from None
