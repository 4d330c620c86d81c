"""
The driver node's reports: joint_states, driver_state and diagnostics, from the cycle.

driver_state says the driver's state with the node's lifecycle counted in, on each change and
again every ``STATE_REPUBLISH`` for late subscribers; diagnostics carry each axis at their rate
and every new EMCY at once. :class:`Reports` is a part of :class:`DriverNode`.
"""

import time

from crossstrip_ros.driver.state import DriverState
from crossstrip_ros.nodes.diagnostic_names import diagnostic_name
from crossstrip_ros.nodes.driver_parameters import _LEVELS
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from sensor_msgs.msg import JointState


class Reports:
    """What the driver node publishes each cycle (a part of DriverNode)."""

    def _publish_joint_states(self):
        feedback = self.master.feedback()
        if any(axis.position is None for axis in feedback):
            return
        msg = JointState()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.name = self.master.joints
        msg.position = [axis.position for axis in feedback]
        msg.velocity = [axis.velocity for axis in feedback]
        self.joint_states.publish(msg)

    def _state(self):
        """Return the DriverState and its reason, the node's lifecycle state counted in."""
        refusal = self._refusal()
        if self.master is None:
            if not self._started.is_set():         # autostart is about to configure
                return DriverState.STARTING, 'starting: configuring (autostart)'
            return DriverState.STOPPED, refusal
        state = self.master.state
        if refusal and state not in (DriverState.STARTING, DriverState.FAULT):
            if not self._started.is_set():         # autostart is about to activate
                return DriverState.STARTING, 'starting: activating (autostart)'
            return DriverState.HALTED, refusal
        return state, '' if state is DriverState.READY else self.master.reason

    def _state_values(self, reason):
        values = {'reason': reason}
        homed = {a.config.joint: a.homed for a in self.master.axes} if self.master else {}
        for joint in self._joints:
            values[f'{joint}_homed'] = str(homed.get(joint, False)).lower()
        # What a planner needs to time its trajectories by (a trajectory faster than the
        # profile is refused whole), and the refusals, so that it learns of one at once.
        for name in ('profile_velocity', 'profile_acceleration'):
            values[name] = ','.join(f'{float(v):g}' for v in self.values[name])
        values['rejected_commands'] = str(self._rejections)
        values['last_rejection'] = self._last_rejection
        return values

    def _publish_state(self, republish=False):
        """
        Publish driver_state (and diagnostics) when the state or what it says changes.

        With ``republish``, the same state again: a subscriber that matched after the last
        change hears it now, not at the DDS writer's next heartbeat (seconds with Fast DDS).
        """
        state, reason = self._state()
        values = self._state_values(reason)
        published = (state, tuple(values.items()))
        changed = published != self._published_state
        if not changed and not republish:
            return
        self._published_state = published
        self._state_sent = time.monotonic()
        self.driver_state.publish(DiagnosticStatus(
            level=_LEVELS[state], name=self.get_fully_qualified_name(), message=state.value,
            hardware_id=f"{self.values['can_interface']}:{self.values['can_channel']}",
            values=[KeyValue(key=k, value=v) for k, v in values.items()]))
        if changed:
            self._publish_diagnostics()

    def _publish_diagnostics(self):
        self._diagnosed = time.monotonic()
        msg = DiagnosticArray()
        msg.header.stamp = self.get_clock().now().to_msg()
        master = self.master
        if master is None:
            msg.status.append(DiagnosticStatus(
                level=DiagnosticStatus.STALE, name=diagnostic_name(self, 'bus'),
                message=self._refusal(),
                hardware_id=f"{self.values['can_interface']}:{self.values['can_channel']}",
                values=[KeyValue(key='bus_state', value='closed'),
                        KeyValue(key='rejected_commands', value=str(self._rejections)),
                        KeyValue(key='last_rejection', value=self._last_rejection)]))
            self.diagnostics.publish(msg)
            return
        level = _LEVELS[master.state]
        for axis, feedback in zip(master.axes, master.feedback()):
            statusword, position, _, feedback_age, heartbeat_age = feedback
            state = axis.state
            values = {
                'cia402_state': state.value if state else 'unknown',
                'statusword': '' if statusword is None else f'0x{statusword:04X}',
                'position': '' if position is None else f'{position:.9f}',
                'last_emcy': axis.last_emcy,
                'heartbeat_age': '' if heartbeat_age is None else f'{heartbeat_age:.3f}',
                'feedback_age': '' if feedback_age is None else f'{feedback_age:.3f}',
                'homed': str(axis.homed).lower(),
                'not_homed_because': axis.unreferenced,
                'last_homing': axis.homing_record,
                'stalled': axis.stalled,
                'malformed_frames': str(axis.malformed_frames),
                'malformed_emcys': str(axis.malformed_emcys),
                'callback_errors': str(axis.callback_errors.count),
                'last_callback_error': axis.callback_errors.last,
                'driver_state': master.state.value,
                'warnings': '; '.join(axis.warnings),
            }
            msg.status.append(DiagnosticStatus(
                level=DiagnosticStatus.ERROR if axis.stalled or axis.callback_errors.count
                else level,
                name=diagnostic_name(self, axis.config.joint), message=master.reason,
                hardware_id=f'canopen node {axis.config.node_id}',
                values=[KeyValue(key=k, value=v) for k, v in values.items()]))
        bus = master.network.bus
        bus_state = getattr(getattr(bus, 'state', None), 'name', 'unknown') if bus else 'closed'
        heartbeat = master.heartbeat
        values = {
            'bus_state': bus_state, 'error_frames': str(master.bus_watch.count),
            'fault': master.fault, 'rejected_commands': str(self._rejections),
            'last_rejection': self._last_rejection,
            'heartbeat_age': f'{heartbeat.age():.3f}', 'heartbeat_errors': str(heartbeat.errors),
            'heartbeat_last_error': heartbeat.last_error,
            'longest_cycle_gap': f'{master.awake.longest_gap:.3f}',
        }
        msg.status.append(DiagnosticStatus(
            level=DiagnosticStatus.ERROR if master.state is DriverState.FAULT
            else DiagnosticStatus.OK,
            name=diagnostic_name(self, 'bus'), message=master.reason,
            hardware_id=f'{master.config.can_interface}:{master.config.can_channel}',
            values=[KeyValue(key=k, value=v) for k, v in values.items()]))
        self.diagnostics.publish(msg)
