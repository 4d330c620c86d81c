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
