"""Clients of the running robot that scripts use: joint moves and tracker measurements."""

from crossstrip_ros.clients.joints import in_plane_error, JointClient, spinning, \
    TrackerError

__all__ = ['in_plane_error', 'JointClient', 'spinning', 'TrackerError']
