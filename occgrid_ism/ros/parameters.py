"""Parameter declaration shared by the nodes: descriptors with ranges, one typed error."""

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.validate_topic_name import validate_topic_name

__all__ = ['ParameterError', 'declare', 'startup_declare', 'validate_topic']


class ParameterError(ValueError):
    """A parameter value a node cannot start with; the message names parameter and value."""


def declare(node, name, default, description, lo=None, hi=None, read_only=False):
    """
    Declare ``name`` on ``node`` with a descriptor (and range), return its value.

    rclpy's own refusals (out of range, wrong type) become a ParameterError naming the parameter.
    A ``read_only`` parameter takes its value at start-up (overrides, parameter files) and
    refuses later changes, for values the node cannot apply while running.
    """
    descriptor = ParameterDescriptor(description=description, read_only=bool(read_only))
    if lo is not None and isinstance(default, float):
        descriptor.floating_point_range = [FloatingPointRange(from_value=lo, to_value=hi)]
    elif lo is not None and isinstance(default, int) and not isinstance(default, bool):
        descriptor.integer_range = [IntegerRange(from_value=lo, to_value=hi, step=1)]
    try:
        return node.declare_parameter(name, default, descriptor).value
    except Exception as exc:  # rclpy raises several types for out-of-range and bad types
        raise ParameterError(f'parameter {name!r}: {exc}') from None


def startup_declare(node):
    """
    Return ``declare(name, default, description, lo=None, hi=None)`` of read-only parameters.

    For nodes that read every parameter at start-up only: a change while running is refused,
    never accepted and ignored.
    """
    def declare_read_only(name, default, description, lo=None, hi=None):
        return declare(node, name, default, description, lo, hi, read_only=True)
    return declare_read_only


def validate_topic(name, value):
    """Return topic name ``value`` of parameter ``name``, or raise a ParameterError naming both."""
    try:
        validate_topic_name(value)
    except Exception as exc:  # InvalidTopicNameException, or a TypeError for a non-string
        raise ParameterError(f'parameter {name!r} is {value!r}; allowed: a valid ROS topic name '
                             f'({exc})') from None
    return value
