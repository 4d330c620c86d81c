"""
NMT commands to one drive, for commissioning: what the master does with each.

The driver relies on the configuration it wrote at boot, so a command that takes a drive out
of NMT operational takes it out of the driver's hands too (fail closed: what was changed
meanwhile is unknown):

- ``stop`` and ``pre-operational``: the axis is no longer the driver's; the driver is in fault
  until ``recover``, which boots and configures the drive again.
- ``reset-node`` and ``reset-communication``: the reset begins a boot of that axis, as recover
  does, and the driver returns to where it was (disabled, or configured) once the drive is
  configured again. Reset node restarts the drive's application: a drive that must be homed
  has lost its position reference.
- ``start``: sent as it is; a drive the driver took out stays out until recover.

Only while the drives are disabled (``enable false``), configured (the lifecycle's inactive)
or in fault, and never to an axis that is powered or booting. :class:`MasterNmt` is a part of
:class:`SlideMaster`.
"""

from crossstrip_ros.driver import commissioning
from crossstrip_ros.driver.boot import NO_HOMING
from crossstrip_ros.driver.commissioning import NMT_COMMANDS, RESETS
from crossstrip_ros.driver.state import MasterPhase

# The phases with nothing under way: no boot, enabling, homing or stop waits for a drive.
NMT_PHASES = (MasterPhase.CONFIGURED, MasterPhase.DISABLED, MasterPhase.FAULT)


class MasterNmt:
    """NMT commands by the commissioning service (a part of SlideMaster)."""

    def nmt_refusal(self, axis, command):
        """Return why ``command`` may not go to ``axis`` now ('' if it may)."""
        refusal = commissioning.nmt_refusal(command, commissioning.powered(axis.state))
        if refusal:
            return refusal
        if self._phase not in NMT_PHASES:
            return (f'the driver is {self.reason}: NMT commands go only to disabled drives '
                    f'(enable false first, and wait for it)')
        if axis.busy:
            return f'{axis.config.joint} is being booted or switched: try again when it is done'
        return ''

    def nmt(self, axis, command):
        """Send ``command`` to ``axis`` (judged by :meth:`nmt_refusal` first); return events."""
        joint = axis.config.joint
        if command in RESETS:
            return self._nmt_reset(axis, command)
        axis.nmt_command(NMT_COMMANDS[command])
        if command == 'start':
            return [('info', f'{joint}: NMT start sent' + (
                '' if axis.operational else '; the driver takes the drive back only by '
                                            'recover, which configures it again'))]
        # The drive answers no PDO now and may be configured by hand: not the driver's.
        axis.operational = False
        reason = (f'{joint}: NMT {command} by ~/nmt: the drive is out of operation; '
                  f'call recover to configure it again')
        if self._phase is MasterPhase.FAULT:
            return [('warning', f'{reason} (while in fault: {self.fault})')]
        self._trip(reason)
        return [('warning', reason)]

    def _nmt_reset(self, axis, command):
        joint, node = axis.config.joint, axis.config.node_id
        events = [('info', f'{joint}: NMT {command} by ~/nmt: booting drive node {node} '
                           f'and configuring it again')]
        keeps = command == 'reset-communication'
        axis.start_boot(keep_homing=keeps, reset=NMT_COMMANDS[command])
        if not keeps and axis.config.homing_method != NO_HOMING:
            events += self._reference_lost(
                axis, 'NMT reset-node by ~/nmt: its position reference is lost')
        if self._phase is not MasterPhase.FAULT:
            # Back where it was once booted (see step()), not enabled as at start.
            self._boot_returns_to = self._phase
            self._phase = MasterPhase.BOOTING
        return events
