"""
Write the generated part of doc/interfaces.md: each node's topics and parameters, from the code.

The nodes declare their parameters (name, default, range, settable, description) and list
their topics for ``--help``; this prints the same as markdown, and test/test_docs.py holds the
page to it. Run after changing a node's parameters or topics:

  python doc/reference.py > /tmp/reference.md   # then paste between the markers
"""

from pathlib import Path
import sys

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from crossstrip_ros.nodes import driver_node, kinematics_node, trajectory_node  # noqa: E402
from crossstrip_ros.nodes import tracker_node  # noqa: E402
from crossstrip_ros.nodes.parameters import UNKNOWN_PARAMETERS  # noqa: E402

# (node name, the executable that starts it, its module, what it is when the name says little)
NODES = (('crossstrip_driver', 'driver', driver_node, ''),
         ('crossstrip_kinematics', 'kinematics', kinematics_node, ''),
         ('crossstrip_trajectory', 'trajectory', trajectory_node, ''),
         ('crossstrip_tracker', 'testbed', tracker_node, "the testbed's simulated tracker"))


def _cell(text):
    return str(text).replace('|', '\\|')


def reference():
    """Return the markdown of every node's topics and parameters."""
    out = []
    for node, executable, module, what in NODES:
        out += [f'### `{node}` (`{executable}`)' + (f': {what}' if what else ''), '']
        topics = []
        for line in module.TOPICS:
            if line.startswith('           ') and topics:
                topics[-1] += ' ' + line.strip()
            else:
                topics.append(line.strip())
        out += [f'- {_cell(" ".join(topic.split()))}' for topic in topics]
        out += ['', '| parameter | default | range | set while running | what it is |',
                '|---|---|---|---|---|']
        for spec in tuple(module.PARAMETERS) + (UNKNOWN_PARAMETERS,):
            bounds = f'{spec.low} … {spec.high}' if spec.low is not None else ''
            out.append(f'| `{spec.name}` | `{spec.default!r}` | {bounds} | '
                       f'{"" if spec.read_only else "yes"} | {_cell(spec.description)} |')
        out.append('')
    return '\n'.join(out)


if __name__ == '__main__':
    print(reference())
