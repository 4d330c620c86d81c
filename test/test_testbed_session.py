"""The testbed's session record: one file per testbed driver, and never a stale 'running'."""

import os

# As a module: a class named Test* among a test's globals is one pytest tries to collect.
from crossstrip_ros.demo import testbed as testbed_module
from crossstrip_ros.driver.session import SessionRecord


def test_testbed_runs_share_one_record_and_start_clean(context, tmp_path, monkeypatch):
    monkeypatch.setenv('ROS_HOME', str(tmp_path))
    path = tmp_path / 'crossstrip_ros' / 'crossstrip_driver@virtual-testbed.session.yaml'
    SessionRecord(str(path)).mark_running()          # a testbed killed last time
    for _ in range(2):
        testbed = testbed_module.Testbed(context=context, with_tracker=False)
        try:
            # Its simulated drives are new: the record says clean, and homing is not held.
            assert SessionRecord(str(path)).unclean_stop() == ''
        finally:
            testbed.close()
            for node in testbed.nodes:
                node.destroy_node()
    assert os.listdir(tmp_path / 'crossstrip_ros') == [path.name]
