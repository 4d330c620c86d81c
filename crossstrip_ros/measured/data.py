"""The measurement CSV: loading with errors that name file, line and column, and saving."""

import csv
from dataclasses import dataclass
import math

import numpy as np

COLUMNS = ('q1', 'q2', 's', 'x', 'y', 'z')


class MeasurementError(ValueError):
    """A measurement file is malformed; the message names the file, line and column."""


@dataclass(frozen=True)
class Measurements:
    """Measured points, one entry per row: joints, arc length of the mark, position (m)."""

    q1: np.ndarray
    q2: np.ndarray
    s: np.ndarray
    x: np.ndarray
    y: np.ndarray
    z: np.ndarray
    source: str = ''

    def poses(self):
        """Return [(q1, q2, row indices sorted by s)] in the order poses first appear."""
        order, groups = [], {}
        for row, key in enumerate(zip(self.q1.tolist(), self.q2.tolist())):
            if key not in groups:
                groups[key] = []
                order.append(key)
            groups[key].append(row)
        return [(q1, q2, np.array(sorted(groups[(q1, q2)], key=lambda r: self.s[r])))
                for q1, q2 in order]

    def __len__(self):
        return len(self.q1)


def load_csv(path):
    """Read a measurement CSV; raise MeasurementError naming the file, line and column."""
    try:
        handle = open(path, newline='')
    except OSError as error:
        raise MeasurementError(f'{path}: cannot read: {error.strerror}') from None
    with handle:
        rows = [(number, row) for number, row in enumerate(csv.reader(handle), start=1)
                if row and not row[0].lstrip().startswith('#')]
    if not rows:
        raise MeasurementError(f'{path}: no header line (expected {",".join(COLUMNS)})')
    header_line, header = rows[0]
    names = [name.strip() for name in header]
    missing = [name for name in COLUMNS if name not in names]
    extra = [name for name in names if name not in COLUMNS]
    if missing or extra or len(names) != len(set(names)):
        raise MeasurementError(f'{path}:{header_line}: header must name the columns '
                               f'{",".join(COLUMNS)} once each (missing {missing}, '
                               f'unexpected {extra})')
    index = [names.index(name) for name in COLUMNS]
    values = []
    for number, row in rows[1:]:
        if len(row) != len(names):
            raise MeasurementError(f'{path}:{number}: expected {len(names)} fields, got '
                                   f'{len(row)}')
        parsed = []
        for column, i in zip(COLUMNS, index):
            text = row[i].strip()
            try:
                value = float(text)
            except ValueError:
                raise MeasurementError(f'{path}:{number}: column {column}: {text!r} is not a '
                                       f'number') from None
            if not math.isfinite(value):
                raise MeasurementError(f'{path}:{number}: column {column}: {text!r} is not '
                                       f'finite')
            parsed.append(value)
        if parsed[2] < 0.0:
            raise MeasurementError(f'{path}:{number}: column s: arc length {parsed[2]} m is '
                                   f'negative')
        values.append(parsed)
    if not values:
        raise MeasurementError(f'{path}: no measured points after the header')
    columns = np.array(values).T
    return Measurements(*columns, source=str(path))


class CsvWriter:
    """
    Write measurement rows as they come (each flushed): a run that stops keeps its rows.

    A with-statement closes the file; :func:`load_csv` reads what it wrote.
    """

    def __init__(self, path, comment='', append=False):
        self.path = path
        # Appending continues a CSV this class wrote (calibrate --resume): its header stands.
        self._handle = open(path, 'a' if append else 'w', newline='')
        self._writer = csv.writer(self._handle)
        if not append:
            for line in comment.splitlines():
                self._handle.write(f'# {line}\n')
            self._writer.writerow(COLUMNS)
        self._handle.flush()
        self.rows = 0

    def write(self, rows):
        """Append rows of (q1, q2, s, x, y, z) and flush them to the file."""
        for row in rows:
            self._writer.writerow([f'{float(value):.9g}' for value in row])
            self.rows += 1
        self._handle.flush()

    def close(self):
        """Close the file."""
        self._handle.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def save_csv(path, data, comment=''):
    """Write measurements in the CSV format :func:`load_csv` reads."""
    with CsvWriter(path, comment) as writer:
        writer.write(zip(data.q1, data.q2, data.s, data.x, data.y, data.z))


def from_rows(rows, source=''):
    """Return Measurements from rows of (q1, q2, s, x, y, z)."""
    columns = np.array(rows, dtype=float).reshape(-1, len(COLUMNS)).T
    return Measurements(*columns, source=source)
