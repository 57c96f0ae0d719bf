"""
Planar poses ``(x, y, yaw)``: composition, inverse and the wrapped yaw.

A pose ``a`` maps points of its frame into its parent frame; ``compose(a, b)`` is the pose ``b``
given in ``a``'s frame seen from ``a``'s parent (the SE(2) product), as a sensor's mount composed
with the robot's pose gives the sensor's pose in the map.
"""

import math

__all__ = ['compose', 'invert', 'wrap_angle']


def wrap_angle(angle):
    """Angle wrapped to ``[-pi, pi)``, radians."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def compose(a, b):
    """
    Planar pose ``a ∘ b``: pose ``b``, given in the frame of pose ``a``, in ``a``'s parent frame.

    Parameters
    ----------
    a, b : tuple of float
        ``(x, y, yaw)``.

    Returns
    -------
    tuple of float
        ``(x, y, yaw)``, the yaw wrapped to ``[-pi, pi)``.

    Examples
    --------
    >>> x, y, yaw = compose((1.0, 0.0, math.pi / 2), (2.0, 0.0, 0.0))
    >>> round(x, 9), round(y, 9), round(yaw, 9)
    (1.0, 2.0, 1.570796327)

    """
    ax, ay, ayaw = a
    bx, by, byaw = b
    c, s = math.cos(ayaw), math.sin(ayaw)
    return ax + c * bx - s * by, ay + s * bx + c * by, wrap_angle(ayaw + byaw)


def invert(a):
    """Return the inverse of planar pose ``a``: composed with ``a``, it gives the identity."""
    ax, ay, ayaw = a
    c, s = math.cos(ayaw), math.sin(ayaw)
    return -c * ax - s * ay, s * ax - c * ay, wrap_angle(-ayaw)
