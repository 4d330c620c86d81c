"""
A driver that late joiners find at once: its DDS participant announces itself often.

(The trajectory node takes the same profile: its reliable writers' faster heartbeats get its
last stop acknowledged before it exits; see config/fastdds_driver.xml.)

Fast DDS announces a participant every 3 s; a node started while the driver runs often learns
of it only at the next announcement (measured 0.02-2.7 s on loopback), and so hears
driver_state late however often it is published. config/fastdds_driver.xml shortens the
driver's announcement period to 0.25 s. It is used only with Fast DDS and only when the user
has set no profile file of their own (theirs wins: we never edit a lab's DDS set-up).

With the discovery range LOCALHOST, config/fastdds_driver_loopback.xml instead: the same, and
the loopback set-up over UDP alone, without rmw_fastrtps's shared-memory transport, through
which a stopped reader process can hold a publish, and with it the driver's control cycle,
for a second (the file says how). The process then runs with the range SYSTEM_DEFAULT (so
that rmw_fastrtps does not add its own transports); the file keeps it on 127.0.0.1. With
static peers (ROS_STATIC_PEERS, which that set-up would drop) the range is left as it is.
"""

import os

from crossstrip_ros.resources import shared_file

PROFILE_VARIABLES = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')
RANGE = 'ROS_AUTOMATIC_DISCOVERY_RANGE'


def announce_often(environ=os.environ):
    """Point Fast DDS at the driver's profile (before rclpy starts); return the path or ''."""
    rmw = environ.get('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp')
    if not rmw.startswith('rmw_fastrtps') or any(environ.get(v) for v in PROFILE_VARIABLES):
        return ''
    if environ.get(RANGE) == 'LOCALHOST' and not environ.get('ROS_STATIC_PEERS'):
        path = shared_file('config/fastdds_driver_loopback.xml')
        environ[RANGE] = 'SYSTEM_DEFAULT'
    else:
        path = shared_file('config/fastdds_driver.xml')
    environ['FASTRTPS_DEFAULT_PROFILES_FILE'] = path
    return path
