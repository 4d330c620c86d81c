"""
Recording a measurement run to the CSV as it goes, and reporting it as the paper does.

A run is an iterable of poses (:class:`crossstrip_ros.clients.grid.Pose`: anything with
``rows(length)``); a move that fails or a tracker that stops ends it cleanly, with every pose
before in the file. Used by ``paper_experiment`` and ``calibrate``.
"""

from contextlib import closing
import os
import sys

from crossstrip_ros.measured.cli import calibrate_and_report, write_figures
from crossstrip_ros.measured.data import CsvWriter, load_csv, MeasurementError
from crossstrip_ros.measured.report import evaluate, format_report, summarize


def record(poses, writer, length, on_pose=None):
    """
    Write each pose's rows to ``writer`` (a CsvWriter) as it is measured.

    Returns (poses recorded, the error that stopped the run or None): a move that failed
    (RuntimeError) or a tracker that sent nothing usable (TrackerError) ends the run
    cleanly, with every pose before it in the file.
    """
    recorded = []
    try:
        for number, pose in enumerate(poses, start=1):
            writer.write(pose.rows(length))
            recorded.append(pose)
            if on_pose is not None:
                on_pose(number, pose)
    except RuntimeError as error:          # TrackerError is one
        return recorded, error
    return recorded, None


def measure_and_report(run, out, model, figures, prog, on_pose, comment, yaml_path=None,
                       folds=5, append=False):
    """
    Record the poses of ``run`` to the CSV ``out``, then report them as the paper does.

    With ``yaml_path``, also fit the model and write the calibrated parameters; with
    ``append``, the poses are added to those ``out`` holds and all are reported. Returns the
    exit status: 0, or 1 when the run stopped early (the CSV keeps the poses before).
    """
    os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
    with CsvWriter(out, comment, append) as writer, closing(run):
        recorded, error = record(run, writer, model.length, on_pose)
    print(f'measurements: {os.path.abspath(out)} ({len(recorded)} poses)')
    if error is not None:
        print(f'{prog}: stopped: {error}', file=sys.stderr)
    if not recorded and not append:
        return 1
    try:
        data = load_csv(out)
    except MeasurementError as bad:
        print(f'{prog}: {bad}', file=sys.stderr)
        return 1
    errors = evaluate(model, data)
    summary = summarize(errors, model.length)
    print(format_report(errors, summary, model.length, "Model error (the paper's model)"))
    figure_sets = [(model, errors, summary, 'report')]
    fitted = True
    if yaml_path and error is None:
        try:
            figure_sets.append(calibrate_and_report(data, model, yaml_path, folds))
        except ValueError as bad:           # too few poses for the fit: no YAML, and why
            print(f'{prog}: no calibration written: {bad}', file=sys.stderr)
            fitted = False
    write_figures(data, figure_sets, figures)
    return 0 if error is None and fitted else 1
