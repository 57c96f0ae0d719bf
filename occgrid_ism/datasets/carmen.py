"""
CARMEN robot logs: the ``FLASER`` laser scans with their corrected poses.

A CARMEN log holds one message per line, its type first. This module reads the front-laser
messages::

    FLASER n r_1 ... r_n x y theta odom_x odom_y odom_theta ipc_timestamp hostname logger_timestamp

``n`` ranges (metres) at equal angular steps from the robot's right (-90 degrees) across its
front, then the laser's pose (for the Radish "corrected" logs, the pose after scan matching),
the odometry pose and the time stamps. Every other line (``ODOM``, ``PARAM``, ``NEFF``,
comments, blank lines) is counted and skipped. The reader needs no ROS; ``.gz`` files are read
as they are.
"""

from dataclasses import dataclass
import gzip
import math

import numpy as np

__all__ = ['LaserScan', 'CarmenLog', 'CarmenError', 'parse_flaser', 'format_flaser',
           'read_carmen', 'beam_angles']

#: Angular step of the Radish logs' lasers (1 degree), and the bearing of their first beam.
DEFAULT_STEP = math.radians(1.0)
DEFAULT_START = -math.pi / 2.0


class CarmenError(ValueError):
    """A log line that cannot be read; the message names the file and the line."""


@dataclass(frozen=True)
class LaserScan:
    """
    One laser scan of a log.

    Attributes
    ----------
    ranges : ndarray of float
        Range of each beam, metres, first beam the most clockwise.
    angles : ndarray of float
        Bearing of each beam in the laser frame, radians, counter-clockwise positive.
    pose : tuple of float
        ``(x, y, theta)`` of the laser in the map (the log's corrected pose).
    odometry : tuple of float
        ``(x, y, theta)`` from the robot's odometry.
    timestamp : float
        The message's ``ipc_timestamp``, seconds.
    line : int
        Line number in the log (1-based), for messages.

    """

    ranges: np.ndarray
    angles: np.ndarray
    pose: tuple
    odometry: tuple
    timestamp: float
    line: int = 0


@dataclass
class CarmenLog:
    """
    What :func:`read_carmen` found in a log.

    Attributes
    ----------
    scans : list of LaserScan
        The ``FLASER`` scans, in log order.
    skipped : dict
        Lines of other types, counted by their first word (``'#'`` for comments, ``''`` for
        blank lines).
    bad : list of str
        With ``strict=False``: the reason each unreadable ``FLASER`` line was dropped.

    """

    scans: list
    skipped: dict
    bad: list


def beam_angles(n, start=DEFAULT_START, step=DEFAULT_STEP):
    """Bearings of ``n`` beams: ``start + i * step``, radians."""
    return start + step * np.arange(int(n))


def parse_flaser(line, start=DEFAULT_START, step=DEFAULT_STEP, where='<line>', line_no=0):
    """
    Read one ``FLASER`` line.

    Parameters
    ----------
    line : str
        The whole line, ``FLASER`` first.
    start, step : float
        Bearing of the first beam and the step between beams, radians.
    where : str
        Name of the source for error messages.
    line_no : int
        Line number, kept in the scan and used in error messages.

    Returns
    -------
    LaserScan

    Raises
    ------
    CarmenError
        If the line is not a complete ``FLASER`` message: a wrong word count, a field that is
        not a number, a non-finite pose or a negative range.

    """
    fields = line.split()
    here = f'{where}:{line_no}'
    if not fields or fields[0] != 'FLASER':
        raise CarmenError(f'{here}: not a FLASER message')
    try:
        n = int(fields[1])
    except (IndexError, ValueError):
        raise CarmenError(f'{here}: FLASER needs a beam count, got '
                          f'{fields[1] if len(fields) > 1 else "nothing"!r}') from None
    if n < 1:
        raise CarmenError(f'{here}: beam count {n} must be positive')
    # n ranges, laser pose (3), odometry pose (3), ipc_timestamp, hostname, logger_timestamp.
    if len(fields) < 2 + n + 7:
        raise CarmenError(f'{here}: FLASER with {n} beams needs {n + 9} fields or more, got '
                          f'{len(fields)} (truncated line?)')
    try:
        ranges = np.array(fields[2:2 + n], dtype=float)
        numbers = [float(v) for v in fields[2 + n:2 + n + 7]]
    except ValueError as exc:
        raise CarmenError(f'{here}: a FLASER field is not a number ({exc})') from None
    if not all(math.isfinite(v) for v in numbers[:6]):
        raise CarmenError(f'{here}: the FLASER poses must be finite, got {numbers[:6]}')
    if np.any(np.isnan(ranges)) or np.any(ranges < 0.0):
        raise CarmenError(f'{here}: FLASER ranges must be numbers >= 0')
    return LaserScan(ranges, beam_angles(n, start, step), tuple(numbers[0:3]),
                     tuple(numbers[3:6]), numbers[6], line_no)


def format_flaser(scan, hostname='occgrid_ism'):
    """Write a scan back as one ``FLASER`` line (no newline); :func:`parse_flaser` reads it."""
    values = [f'{r:.6g}' for r in scan.ranges]
    pose = [f'{v:.9g}' for v in tuple(scan.pose) + tuple(scan.odometry)]
    ts = f'{scan.timestamp:.6f}'
    return ' '.join(['FLASER', str(len(values))] + values + pose + [ts, hostname, ts])


def read_carmen(source, start=DEFAULT_START, step=DEFAULT_STEP, strict=True):
    """
    Read the ``FLASER`` scans of a CARMEN log.

    Parameters
    ----------
    source : str or iterable of str
        A path (``.gz`` read as gzip) or the lines themselves.
    start, step : float
        Bearing of the first beam and the step between beams, radians (Radish logs: -90 and 1
        degree).
    strict : bool
        Raise on an unreadable ``FLASER`` line (default); with ``False`` drop it and record why
        in :attr:`CarmenLog.bad`.

    Returns
    -------
    CarmenLog

    Raises
    ------
    CarmenError
        A file that cannot be read, or (``strict``) a bad ``FLASER`` line; the message names the
        file and line.

    """
    if isinstance(source, str):
        where = source
        try:
            opener = gzip.open if source.endswith('.gz') else open
            with opener(source, 'rt', encoding='utf-8', errors='replace') as f:
                lines = f.readlines()
        except (OSError, EOFError) as exc:
            raise CarmenError(f'{source}: cannot be read ({exc})') from None
    else:
        where, lines = '<lines>', source
    scans, skipped, bad = [], {}, []
    for line_no, line in enumerate(lines, 1):
        first = line.split(maxsplit=1)[0] if line.strip() else ''
        if first.startswith('#'):
            first = '#'
        if first != 'FLASER':
            skipped[first] = skipped.get(first, 0) + 1
            continue
        try:
            scans.append(parse_flaser(line, start, step, where, line_no))
        except CarmenError as exc:
            if strict:
                raise
            bad.append(str(exc))
    return CarmenLog(scans, skipped, bad)
