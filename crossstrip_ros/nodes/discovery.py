"""
A driver that late joiners find at once: its DDS participant announces itself often.

(The trajectory node takes the same profile: its reliable writers' faster heartbeats get its
last stop acknowledged before it exits; see config/fastdds_driver.xml.)

Fast DDS announces a participant every 3 s; a node started while the driver runs often learns
of it only at the next announcement (measured 0.02-2.7 s on loopback), and so hears
driver_state late however often it is published. config/fastdds_driver.xml shortens the
driver's announcement period to 0.25 s. It is used only with Fast DDS and only when the user
has set no profile file of their own (theirs wins: we never edit a lab's DDS set-up).
"""

import os

from crossstrip_ros.resources import shared_file

PROFILE_VARIABLES = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')


def announce_often(environ=os.environ):
    """Point Fast DDS at the driver's profile (before rclpy starts); return the path or ''."""
    rmw = environ.get('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp')
    if not rmw.startswith('rmw_fastrtps') or any(environ.get(v) for v in PROFILE_VARIABLES):
        return ''
    path = shared_file('config/fastdds_driver.xml')
    environ['FASTRTPS_DEFAULT_PROFILES_FILE'] = path
    return path
