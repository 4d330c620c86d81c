"""
The driver node's commissioning services: ``~/sdo_read``, ``~/sdo_write``, ``~/nmt`` by joint.

As the other services do (:mod:`crossstrip_ros.nodes.driver_services`): the call hands its
work to the control cycle, which judges it (the axis's state is the cycle's) and puts the
transfer on the axis's SDO worker (canopen's SDO client is not thread-safe; the cycle never
waits for a drive); the call waits for the answer with a deadline. The rules and the values'
encoding: :mod:`crossstrip_ros.driver.commissioning`; what an NMT command does to the driver:
:mod:`crossstrip_ros.driver.master_nmt`. :class:`Commissioning` is a part of
:class:`DriverNode`.
"""

from concurrent.futures import Future

from crossstrip_ros.cia402.codes import sdo_abort_text
from crossstrip_ros.driver import commissioning
from crossstrip_ros.driver.commissioning import CommissioningError


def _transfer_error(error, timeout):
    from canopen import SdoAbortedError, SdoCommunicationError

    if isinstance(error, SdoAbortedError):
        return sdo_abort_text(error.code)
    if isinstance(error, SdoCommunicationError):
        return f'the drive did not answer ({error}; sdo_timeout {timeout:g} s)'
    return f'{type(error).__name__}: {error}'


class Commissioning:
    """SDO reads and writes of one drive's dictionary, NMT commands (a part of DriverNode)."""

    def _axis_named(self, joint):
        """Return the axis of ``joint``; CommissioningError if none (or not configured)."""
        axes = self.master.axes
        for axis in axes:
            if axis.config.joint == joint:
                return axis
        raise CommissioningError(f'unknown joint {joint!r} (joints: '
                                 f'{", ".join(a.config.joint for a in axes)})')

    def _unconfigured(self, verb):
        """Return the answer to a call before the drives exist, or None once they do."""
        if self.master is None or not self.master.axes:
            return False, f'{verb}: the driver is not configured: no drives yet'
        return None

    def _sdo(self, verb, judge, transfer, done):
        """
        Judge on the cycle, transfer on the axis's worker, answer; return (success, message).

        ``judge()`` (on the cycle) returns the axis or raises CommissioningError;
        ``transfer(axis)`` (on the cycle) puts the transfer on its SDO worker and returns its
        Future; ``done(result)`` makes the answer.
        """
        unconfigured = self._unconfigured(verb)
        if unconfigured:
            return unconfigured
        timeout = self.master.config.sdo_timeout

        def work():
            try:
                axis = judge()
            except CommissioningError as refused:
                return False, f'{verb}: {refused}'
            answer = Future()
            job = transfer(axis)

            def finished(job):
                if job.cancelled():
                    answer.set_result((False, f'{verb}: dropped before it reached the drive '
                                              f'(a stop cancels the SDO work that waits)'))
                    return
                error = job.exception()
                answer.set_result((False, f'{verb}: {_transfer_error(error, timeout)}') if error
                                  else done(job.result()))
            job.add_done_callback(finished)
            return answer
        return self._ask(work, timeout * 2.0, verb=verb)

    def _on_sdo_read(self, request, response):
        joint, index, subindex = request.joint, request.index, request.subindex
        verb = f'sdo_read {joint} 0x{index:04X}:{subindex:02X}'
        found = {}

        def judge():
            commissioning.check_index(index, subindex)
            axis = self._axis_named(joint)
            found['entry'] = commissioning.variable(axis.node.object_dictionary, index,
                                                    subindex)
            return axis

        def done(raw):
            entry = found.get('entry')
            found['raw'] = bytes(raw)
            found['value'] = commissioning.decode(entry, found['raw'])
            name, _ = commissioning.describe(entry)
            return True, f'{verb} ({name or "not in the EDS"}) = {found["value"]}'
        response.success, response.message = self._answer(verb, lambda: self._sdo(
            verb, judge, lambda axis: axis.read_object(index, subindex), done))
        response.name, response.data_type = commissioning.describe(found.get('entry'))
        response.value = found.get('value', '') if response.success else ''
        response.raw = list(found.get('raw', b'')) if response.success else []
        return response

    def _on_sdo_write(self, request, response):
        joint, index, subindex = request.joint, request.index, request.subindex
        verb = f'sdo_write {joint} 0x{index:04X}:{subindex:02X} = {request.value!r}'
        data = {}

        def judge():
            commissioning.check_index(index, subindex)
            axis = self._axis_named(joint)
            refusal = commissioning.write_refusal(index, commissioning.powered(axis.state))
            if refusal:
                raise CommissioningError(refusal)
            entry = commissioning.variable(axis.node.object_dictionary, index, subindex)
            data['bytes'] = commissioning.encode(entry, request.value)
            return axis

        def done(_):
            return True, f'{verb}: written ({data["bytes"].hex(" ")})'
        response.success, response.message = self._answer(verb, lambda: self._sdo(
            verb, judge, lambda axis: axis.write_by_hand(index, subindex, data['bytes']), done))
        return response

    def _on_nmt(self, request, response):
        joint, command = request.joint, request.command
        verb = f'nmt {joint} {command}'
        response.success, response.message = self._answer(verb, lambda: self._nmt(
            verb, joint, command))
        return response

    def _nmt(self, verb, joint, command):
        """Judge and send on the cycle; a reset is answered once its boot is over."""
        unconfigured = self._unconfigured(verb)
        if unconfigured:
            return unconfigured
        master, timeout = self.master, self.values['service_timeout']

        def work():
            try:
                axis = self._axis_named(joint)
            except CommissioningError as refused:
                return False, f'{verb}: {refused}'
            refusal = master.nmt_refusal(axis, command)
            if refusal:
                return False, f'{verb}: {refusal}'
            events = master.nmt(axis, command)
            self._log_events(events)
            if command not in commissioning.RESETS:
                return True, f'{verb}: {events[-1][1]}'

            def booted():
                if axis.busy:
                    return None
                if axis.operational:
                    return True, f'{verb}: drive configured again; the driver is {master.reason}'
                return False, f'{verb}: the drive was not configured again: {master.reason}'
            return self._until(verb, booted, timeout)
        return self._ask(work, timeout, verb=verb)
