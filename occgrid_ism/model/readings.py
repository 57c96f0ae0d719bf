"""
Which range readings carry evidence: REP 117 classification and field-of-view checks.

A ``sensor_msgs/Range`` reading is a value with its own limits and field of view. This module
decides, with plain numbers and no ROS, what the mapper does with one: fuse a detection at ``z``,
fuse a missed detection (``+Inf``, free-space evidence), or count it as dropped for a reason.
Message fields are float32: comparisons against double constants (such as a 180 degree FOV of
``float32(pi)`` > ``math.pi``) allow one float32 rounding step.
"""

import math
from typing import NamedTuple

__all__ = ['Reading', 'classify_range', 'classify_reading', 'FLOAT32_EPS', 'MAX_FOV']

#: Relative rounding step of a float32 field (2**-23), the tolerance of message comparisons.
FLOAT32_EPS = 2.0 ** -23

#: Widest field of view the footprint geometry supports (a half plane), radians.
MAX_FOV = math.pi


class Reading(NamedTuple):
    """
    What one reading is, for the mapper.

    Attributes
    ----------
    kind : str
        ``'hit'`` (a detection at ``z``), ``'miss'`` (no return within range) or ``'drop'``.
    z : float or None
        Range of a hit; ``math.inf`` for a miss; None for a drop.
    fov : float or None
        Field of view of one segment to model the reading with, radians (None for a drop).
    reason : str or None
        Why a reading is dropped: ``too_close``, ``invalid``, ``out_of_range``,
        ``bad_limits`` or ``bad_fov``.
    detail : str
        The offending value, for the log.

    """

    kind: str
    z: float = None
    fov: float = None
    reason: str = None
    detail: str = ''


def classify_range(value, min_range, max_range):
    """
    Classify a Range value per REP 117.

    Parameters
    ----------
    value, min_range, max_range : float
        ``range``, ``min_range`` and ``max_range`` of the message.

    Returns
    -------
    tuple
        ``('hit', z)`` for a valid in-range value, ``('miss', None)`` for ``+Inf`` (no return
        within range: free-space evidence), else ``('drop', reason)`` with reason
        ``too_close`` (-Inf), ``invalid`` (NaN), ``bad_limits`` or ``out_of_range``.

    """
    if not (math.isfinite(min_range) and math.isfinite(max_range)
            and 0.0 <= min_range < max_range):
        return 'drop', 'bad_limits'
    if min_range <= value <= max_range:            # False for NaN and +-Inf
        return 'hit', float(value)
    if value == -math.inf:
        return 'drop', 'too_close'
    if value == math.inf:
        return 'miss', None
    if math.isnan(value):
        return 'drop', 'invalid'
    return 'drop', 'out_of_range'


def segment_fov_of(message_fov, configured_fov, segments):
    """
    Return the FOV of one segment, or None when the message's FOV is needed and unusable.

    Parameters
    ----------
    message_fov : float
        ``field_of_view`` of the message, radians (float32).
    configured_fov : float or None
        FOV of the whole device from its preset or parameters; None takes the message's.
    segments : int
        Segments of the device.

    """
    if configured_fov is not None:
        return configured_fov / segments
    if math.isfinite(message_fov) and 0.0 < message_fov <= MAX_FOV * (1.0 + FLOAT32_EPS):
        return min(float(message_fov), MAX_FOV)
    return None


def classify_reading(value, field_of_view, min_range, max_range, configured_fov=None,
                     segments=1):
    """
    Decide what the mapper does with one Range reading.

    Parameters
    ----------
    value, field_of_view, min_range, max_range : float
        The message's ``range``, ``field_of_view``, ``min_range`` and ``max_range``.
    configured_fov : float, optional
        FOV of the whole device when its preset or parameters fix it (the message's is then
        ignored); otherwise the message's must lie in ``(0, pi]``, with float32 tolerance.
    segments : int
        Segments of the device; a message of one segment covers ``configured_fov / segments``.

    Returns
    -------
    Reading
        A hit with its ``z``, a miss with ``z = inf`` (the core fuses it at ``z_max``), or a
        drop with its reason.

    Examples
    --------
    >>> import math
    >>> classify_reading(1.5, math.radians(25), 0.03, 2.0).kind
    'hit'
    >>> classify_reading(math.inf, 0.4, 0.03, 2.0).z
    inf
    >>> classify_reading(1.0, 0.0, 0.03, 2.0).reason
    'bad_fov'

    """
    value, message_fov = float(value), float(field_of_view)
    fov = segment_fov_of(message_fov, configured_fov, segments)
    if fov is None:
        return Reading('drop', reason='bad_fov', detail=f'field_of_view={message_fov!r}')
    kind, z = classify_range(value, float(min_range), float(max_range))
    if kind == 'drop':
        detail = (f'min_range={min_range!r} max_range={max_range!r}' if z == 'bad_limits'
                  else f'range={value!r}')
        return Reading('drop', reason=z, detail=detail)
    return Reading(kind, math.inf if kind == 'miss' else z, fov)
