"""
The driver's record of how it last stopped: a small YAML file, written atomically.

A homing method that zeroes the current position (35, 37) is only as good as where the slides
stand. After a clean stop the driver knows it left them; after SIGKILL or a power loss of the
computer it does not: the slides may have moved, and homing there would shift the joint frame
silently. So the driver writes ``running`` when it starts and ``stopped`` (with the joints) when
it shuts down cleanly; a start that finds ``running`` knows the previous one did not stop.
"""

import os
import tempfile
import time

import yaml

RUNNING, STOPPED = 'running', 'stopped'


def default_path(node_name, interface, channel):
    """
    Return $ROS_HOME/crossstrip_ros/<node>@<interface>-<channel>.session.yaml (~/.ros).

    One record per node and bus: the record is about the drives on that bus.
    """
    home = os.environ.get('ROS_HOME') or os.path.join(os.path.expanduser('~'), '.ros')
    name = f'{node_name.strip("/") or "crossstrip_driver"}@{interface}-{channel}'
    safe = ''.join(c if c.isalnum() or c in '-_.@' else '_' for c in name)
    return os.path.join(home, 'crossstrip_ros', f'{safe}.session.yaml')


class SessionRecord:
    """Read and write the record at ``path`` (directories are made as needed)."""

    def __init__(self, path):
        self.path = path

    def previous(self):
        """Return the last record as a dict, or None if there is none (or it is unreadable)."""
        try:
            with open(self.path) as handle:
                record = yaml.safe_load(handle)
        except (OSError, yaml.YAMLError):
            return None
        return record if isinstance(record, dict) else None

    def unclean_stop(self):
        """Return why the previous driver's stop was not clean, or '' if it was (or none ran)."""
        record = self.previous()
        if not record or record.get('state') != RUNNING:
            return ''
        started = record.get('started', 'an unknown time')
        return (f'the previous driver (pid {record.get("pid", "?")}, started {started}) did '
                f'not stop cleanly (killed, or the computer lost power)')

    def _write(self, record):
        directory = os.path.dirname(self.path) or '.'
        os.makedirs(directory, exist_ok=True)
        handle, temporary = tempfile.mkstemp(dir=directory, prefix='.session-')
        with os.fdopen(handle, 'w') as out:
            yaml.safe_dump(record, out, default_flow_style=False)
            out.flush()
            os.fsync(out.fileno())
        os.replace(temporary, self.path)

    def mark_running(self):
        """Note that a driver runs now (this process)."""
        self._write({'state': RUNNING, 'pid': os.getpid(),
                     'started': time.strftime('%Y-%m-%d %H:%M:%S %z')})

    def mark_stopped(self, joints):
        """Note a clean stop with the joints (name -> m) where the slides were left."""
        self._write({'state': STOPPED, 'pid': os.getpid(),
                     'stopped': time.strftime('%Y-%m-%d %H:%M:%S %z'),
                     'joints': {name: float(value) for name, value in joints.items()}})
