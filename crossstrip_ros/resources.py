"""Find the files the package ships in share/crossstrip_ros (config/...)."""

import os

_SOURCE_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def shared_file(relative):
    """
    Return the path of a shipped file such as 'config/slide_drive.eds'.

    From a source checkout it is the file in the repository; from an installed package it is
    the copy under the package's share directory in the ament index.
    """
    in_source = os.path.join(_SOURCE_ROOT, relative)
    if os.path.exists(in_source) and os.path.exists(os.path.join(_SOURCE_ROOT, 'package.xml')):
        return in_source
    from ament_index_python.packages import get_package_share_directory
    return os.path.join(get_package_share_directory('crossstrip_ros'), relative)
