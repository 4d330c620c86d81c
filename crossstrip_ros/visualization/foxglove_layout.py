"""
The Foxglove layout shipped as ``config/foxglove_layout.json``: how the robot is shown live.

A 3-D panel in ``crossstrip_base`` with the backbone, its markers and the tip pose, looking at
the bending plane (x-z); plots of the joints against the commanded ones and of the tip (model
and measured) with an action goal's distance to its target; the goal's and the driver's states
as they change; the goal_status values and the diagnostics. Built with foxglove-sdk's layout
types, so the file is generated, not hand-edited:

    python -m crossstrip_ros.visualization.foxglove_layout > config/foxglove_layout.json
    python -m crossstrip_ros.visualization.foxglove_layout --namespace /robot > robot.json

(the second for a robot whose nodes run in a namespace: every topic under it).
"""

import argparse
import json
import sys

FRAME = 'crossstrip_base'


def _topic(namespace, name):
    return f'{namespace.rstrip("/")}/{name}'


def layout(namespace='/'):
    """Return the robot's Foxglove layout, its topics under ``namespace`` (foxglove.layouts)."""
    import foxglove.layouts as fl

    def topic(name):
        return _topic(namespace, name)

    def series(path, label, **style):
        return fl.PlotSeries(value=path, label=label, **style)

    robot = fl.ThreeDeePanel(title=f'Robot ({FRAME})', config=fl.ThreeDeeConfig(
        follow_tf=FRAME,
        # The bending plane is x-z: seen from -y, the strip upright (+z) at the middle.
        camera_state=fl.ThreeDeeCameraState(distance=0.25, perspective=False, phi=90.0,
                                            theta_offset=0.0, target=(0.0, 0.0, 0.05)),
        topics={
            topic('backbone'): fl.BaseRendererPosesTopicSettings(visible=True, type='line',
                                                                 line_width=0.002),
            topic('backbone_markers'): fl.BaseRendererRosMarkerTopicSettings(visible=True),
            topic('tip_pose'): fl.BaseRendererPoseTopicSettings(visible=True, type='axis',
                                                                axis_scale=0.5),
        }))
    joints = fl.PlotPanel(title='Joints (m)', config=fl.PlotConfig(paths=[
        series(f'{topic("joint_states")}.position[0]', 'q1'),
        series(f'{topic("joint_states")}.position[1]', 'q2'),
        series(f'{topic("joint_command")}.position[0]', 'q1 commanded', line_style='dashed'),
        series(f'{topic("joint_command")}.position[1]', 'q2 commanded', line_style='dashed'),
    ], show_legend=True))
    tip = fl.PlotPanel(title='Tip (m)', config=fl.PlotConfig(paths=[
        series(f'{topic("tip_pose")}.pose.position.x', 'x (model)'),
        series(f'{topic("tip_pose")}.pose.position.z', 'z (model)'),
        series(f'{topic("tip_measured")}.point.x', 'x (measured)', line_style='dotted'),
        series(f'{topic("tip_measured")}.point.z', 'z (measured)', line_style='dotted'),
        series(f'{topic("move_tip/_action/feedback")}.feedback.distance',
               'action goal: distance to target'),
    ], show_legend=True))
    states = fl.StateTransitionsPanel(title='Goal and driver', config=fl.StateTransitionsConfig(
        paths=[fl.StateTransitionsSeries(value=f'{topic("goal_status")}.message', label='goal'),
               fl.StateTransitionsSeries(value=f'{topic("driver_state")}.message',
                                         label='driver')]))
    goal = fl.RawMessagesPanel(title='Last goal_status', config=fl.RawMessagesConfig(
        topic_path=topic('goal_status'), expansion='all'))
    diagnostics = fl.DiagnosticsSummaryPanel(config=fl.DiagnosticsSummaryConfig(
        topic_to_render=topic('diagnostics')))

    def column(*panels):
        return fl.SplitContainer(direction='column', items=[
            fl.SplitItem(proportion=1, content=panel) for panel in panels])

    return fl.Layout(content=fl.SplitContainer(direction='row', items=[
        fl.SplitItem(proportion=3, content=column(robot, states)),
        fl.SplitItem(proportion=2, content=column(joints, tip)),
        fl.SplitItem(proportion=2, content=column(goal, diagnostics)),
    ]))


def layout_json(namespace='/'):
    """Return the layout as the JSON text of config/foxglove_layout.json (indented)."""
    return json.dumps(json.loads(layout(namespace).to_json()), indent=2, sort_keys=True) + '\n'


def main(argv=None):
    """Print the layout's JSON (for a namespace with --namespace)."""
    parser = argparse.ArgumentParser(
        prog='python -m crossstrip_ros.visualization.foxglove_layout',
        description="Print the Foxglove layout of the robot's topics (JSON).")
    parser.add_argument('--namespace', default='/',
                        help="the namespace the robot's nodes run in (default /)")
    args = parser.parse_args(argv)
    if not args.namespace.startswith('/'):
        parser.exit(2, f'error: --namespace must be absolute (/...), got {args.namespace!r}\n')
    sys.stdout.write(layout_json(args.namespace))
    return 0


if __name__ == '__main__':
    sys.exit(main())
