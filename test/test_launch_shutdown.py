"""The sim:=true set-up at a launch's Ctrl-C: the driver still stops its drives cleanly."""

import ast
from pathlib import Path

import pytest

pytestmark = pytest.mark.lab      # the tier (doc/tests-and-benchmarks.md)

LAUNCH = Path(__file__).resolve().parents[1] / 'launch' / 'crossstrip.launch.py'


def test_a_ctrl_c_to_every_process_at_once_still_stops_the_drives_cleanly(tmp_path):
    """
    What ros2 launch does at Ctrl-C: SIGINT to the hub, slide_sim and the driver together.

    The hub and slide_sim linger (the launch file's --linger), so the driver's shutdown stop
    reaches the drives; before, it found the hub gone and recorded an unclean stop.
    """
    import signal
    import subprocess
    import time

    from crossstrip_testing.processes import driver_on_hub, Hub, start_slide_sim
    tree = ast.parse(LAUNCH.read_text())
    linger = next(node.value.value for node in tree.body if isinstance(node, ast.Assign)
                  and [t.id for t in node.targets] == ['LINGER'])
    record = tmp_path / 'session.yaml'
    with Hub(linger=float(linger)) as hub:
        sim = start_slide_sim(hub.url, '--linger', linger, stderr=subprocess.DEVNULL)
        driver = driver_on_hub(hub.url, '-p', f'session_file:={record}')
        deadline = time.monotonic() + 60.0
        while not (record.exists() and 'running' in record.read_text()) and \
                time.monotonic() < deadline:
            time.sleep(0.1)                 # pace: of reading the record, to a deadline
        time.sleep(1.0)                     # window: homed and ready (the record says running)
        for process in (hub.process, sim, driver):
            process.send_signal(signal.SIGINT)
        _, log = driver.communicate(timeout=30)
        sim.wait(30)
    assert 'stopped: drives quick-stopped, disabled at standstill and pre-operational' in log, \
        log[-3000:]
    assert 'not as it should' not in log and 'unclean' not in log, log[-3000:]
    text = record.read_text()
    assert 'stopped' in text and 'unclean' not in text, text
