"""
ROS domains and TCP ports of a test run's own, claimed without races.

Parallel runs on one machine -- two CI jobs, a test run beside the benchmarks, the workers of
one pytest -n run -- must never see each other's nodes nor take each other's hub ports. A
domain or a port is claimed by holding an exclusive lock on a file named after it (fcntl
locks end with the process that holds them, however it ends): no two live processes hold the
same one, and one that died gives its own back. The search starts at a random place, so two
runs do not queue for the same numbers.

Domains: 1 ... 232 (what Fast DDS can map to ports). Ports: 5000 ... 7399, below the ports DDS
uses from 7400 on; a port someone outside these runs took is found when the hub cannot bind
it, and the next one is claimed (:class:`crossstrip_testing.processes.Hub`).
"""

import fcntl
import os
import random
import tempfile

DOMAINS = range(1, 233)
PORTS = range(5000, 7400)
_HELD = []                  # the lock files this process holds (kept open: the claims)
_RANDOM = random.SystemRandom()


def _claim(kind, numbers):
    numbers = list(numbers)
    start = _RANDOM.randrange(len(numbers))
    for number in numbers[start:] + numbers[:start]:
        path = os.path.join(tempfile.gettempdir(), f'crossstrip-ros-{kind}-{number}.lock')
        handle = open(path, 'a')
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        _HELD.append(handle)
        return number
    raise RuntimeError(f'every {kind} of {numbers[0]} ... {numbers[-1]} is claimed by a '
                       f'process of ours')


def claim_domain():
    """Return a ROS domain id no other live process of ours holds (held until we end)."""
    return _claim('domain', DOMAINS)


def claim_port():
    """Return a TCP port on 127.0.0.1 no other live process of ours holds (held until we end)."""
    return _claim('port', PORTS)
