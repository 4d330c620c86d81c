"""
The driver's record of how it last stopped: a small YAML file, written atomically.

A homing method that zeroes the current position (35, 37) is only as good as where the slides
stand. After a clean stop the driver knows it left them; after SIGKILL or a power loss of the
computer it does not: the slides may have moved, and homing there would shift the joint frame
silently. So the driver writes ``running`` when it starts, and when it shuts down what the
drives did: ``stopped`` (with the joints) when every drive was seen to stop and be disabled,
``unclean`` (with why) when not -- a stop the bus could not carry is no clean stop. A start that
finds ``running`` or ``unclean``, or a record it cannot read, takes the stop as unclean (fail
closed); only no record at all (the first start) counts as clean.
"""

import os
import tempfile
import time

import yaml

RUNNING, STOPPED, UNCLEAN = 'running', 'stopped', 'unclean'


def ros_home():
    """Return $ROS_HOME, or ~/.ros when it is not set (where ROS 2 keeps a user's files)."""
    return os.environ.get('ROS_HOME') or os.path.join(os.path.expanduser('~'), '.ros')


def default_path(node_name, interface, channel):
    """
    Return $ROS_HOME/crossstrip_ros/<node>@<interface>-<channel>.session.yaml (~/.ros).

    One record per node and bus: the record is about the drives on that bus.
    """
    name = f'{node_name.strip("/") or "crossstrip_driver"}@{interface}-{channel}'
    safe = ''.join(c if c.isalnum() or c in '-_.@' else '_' for c in name)
    return os.path.join(ros_home(), 'crossstrip_ros', f'{safe}.session.yaml')


class UnreadableRecord(Exception):
    """The record exists but cannot be read; the message says why."""


class SessionRecord:
    """Read and write the record at ``path`` (directories are made as needed)."""

    def __init__(self, path):
        self.path = path

    def previous(self):
        """
        Return the last record as a dict, or None if there is none.

        Raise UnreadableRecord when it exists but cannot be read or is not a record.
        """
        try:
            with open(self.path) as handle:
                record = yaml.safe_load(handle)
        except FileNotFoundError:
            return None
        except (OSError, yaml.YAMLError, UnicodeDecodeError) as error:
            raise UnreadableRecord(f'{type(error).__name__}: {str(error).splitlines()[0]}'
                                   if str(error) else type(error).__name__) from None
        if not isinstance(record, dict) or \
                record.get('state') not in (RUNNING, STOPPED, UNCLEAN):
            raise UnreadableRecord(f'not a session record (it holds {str(record)[:60]!r})')
        return record

    def unclean_stop(self):
        """Return why the previous driver's stop was not clean, or '' if it was (or none ran)."""
        try:
            record = self.previous()
        except UnreadableRecord as why:
            return (f'the session record {self.path} cannot be read ({why}): how the previous '
                    f'driver stopped is unknown')
        if not record or record['state'] == STOPPED:
            return ''
        pid = record.get('pid', '?')
        if record['state'] == UNCLEAN:
            return (f'the previous driver (pid {pid}) did not see its drives stop cleanly '
                    f'({record.get("why", "no reason recorded")})')
        started = record.get('started', 'an unknown time')
        return (f'the previous driver (pid {pid}, started {started}) did not stop cleanly '
                f'(killed, or the computer lost power)')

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
                     'joints': _micrometres(joints)})

    def mark_unclean(self, why, joints):
        """Note a stop the drives were not seen to make (why), with the joints last heard."""
        self._write({'state': UNCLEAN, 'pid': os.getpid(), 'why': why,
                     'stopped': time.strftime('%Y-%m-%d %H:%M:%S %z'),
                     'joints': _micrometres(joints)})


def _micrometres(joints):
    """Return the joints (m) rounded to the micrometre: what the record's figures mean."""
    return {name: round(float(value), 6) for name, value in joints.items()}
