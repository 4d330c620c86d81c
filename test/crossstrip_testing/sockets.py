"""The UDP sockets this process holds: a DDS participant holds several while it lives."""

import os


def udp_sockets():
    """Return the local (address, port) of every UDP socket this process has open."""
    inodes = set()
    for fd in os.listdir('/proc/self/fd'):
        try:
            link = os.readlink(f'/proc/self/fd/{fd}')
        except OSError:
            continue                    # closed while we looked
        if link.startswith('socket:['):
            inodes.add(link[len('socket:['):-1])
    found = []
    for table in ('/proc/self/net/udp', '/proc/self/net/udp6'):
        try:
            with open(table) as rows:
                lines = rows.read().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            fields = line.split()
            if fields[9] in inodes:
                address, port = fields[1].split(':')
                found.append((address, int(port, 16)))
    return sorted(found)
