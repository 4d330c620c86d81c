"""The driver's Fast DDS profile: used only where the user has set none of their own."""

import xml.etree.ElementTree as ElementTree

from crossstrip_ros.nodes.discovery import announce_often
from crossstrip_ros.resources import shared_file


def test_the_profile_is_set_for_fast_dds_when_none_is():
    environ = {}
    path = announce_often(environ)
    assert environ == {'FASTRTPS_DEFAULT_PROFILES_FILE': path}
    assert path == shared_file('config/fastdds_driver.xml')
    # The announcement period it sets: 0.25 s (Fast DDS's default is 3 s).
    namespace = {'dds': 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'}
    period = ElementTree.parse(path).find('.//dds:leaseAnnouncement', namespace)
    assert (period.find('dds:sec', namespace).text,
            period.find('dds:nanosec', namespace).text) == ('0', '250000000')


def test_a_users_profile_or_another_rmw_is_left_alone():
    for environ in ({'FASTRTPS_DEFAULT_PROFILES_FILE': '/lab/dds.xml'},
                    {'FASTDDS_DEFAULT_PROFILES_FILE': '/lab/dds.xml'},
                    {'RMW_IMPLEMENTATION': 'rmw_cyclonedds_cpp'}):
        before = dict(environ)
        assert announce_often(environ) == ''
        assert environ == before


def test_on_localhost_the_profile_is_loopback_udp_without_shared_memory():
    environ = {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
    path = announce_often(environ)
    assert path == shared_file('config/fastdds_driver_loopback.xml')
    # rmw_fastrtps adds its own shared-memory and UDP transports for LOCALHOST: not here.
    assert environ == {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SYSTEM_DEFAULT',
                       'FASTRTPS_DEFAULT_PROFILES_FILE': path}
    namespace = {'dds': 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'}
    root = ElementTree.parse(path).getroot()

    def texts(tag):
        return [element.text for element in root.iter(f'{{{namespace["dds"]}}}{tag}')]
    assert texts('type') == ['UDPv4'] and texts('useBuiltinTransports') == ['false']
    # On loopback only: the one interface, the one peer address, no multicast listener.
    assert texts('address') == ['127.0.0.1', '127.0.0.1']
    assert root.find('.//dds:metatrafficMulticastLocatorList', namespace) is None
    assert texts('maxInitialPeersRange') == ['32']
    period = root.find('.//dds:leaseAnnouncement', namespace)
    assert (period.find('dds:sec', namespace).text,
            period.find('dds:nanosec', namespace).text) == ('0', '250000000')


def test_static_peers_or_another_range_keep_the_range_as_it_is():
    for environ in ({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST', 'ROS_STATIC_PEERS': 'a'},
                    {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET'}):
        before = dict(environ)
        assert announce_often(environ) == shared_file('config/fastdds_driver.xml')
        assert {k: v for k, v in environ.items() if k != 'FASTRTPS_DEFAULT_PROFILES_FILE'} == \
            before
