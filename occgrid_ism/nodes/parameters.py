"""Parameter declaration shared by the nodes: descriptors with ranges, one typed error."""

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

__all__ = ['ParameterError', 'declare']


class ParameterError(ValueError):
    """A parameter value a node cannot start with; the message names parameter and value."""


def declare(node, name, default, description, lo=None, hi=None):
    """
    Declare ``name`` on ``node`` with a descriptor (and range), return its value.

    rclpy's own refusals (out of range, wrong type) become a ParameterError naming the parameter.
    """
    descriptor = ParameterDescriptor(description=description)
    if lo is not None and isinstance(default, float):
        descriptor.floating_point_range = [FloatingPointRange(from_value=lo, to_value=hi)]
    elif lo is not None and isinstance(default, int) and not isinstance(default, bool):
        descriptor.integer_range = [IntegerRange(from_value=lo, to_value=hi, step=1)]
    try:
        return node.declare_parameter(name, default, descriptor).value
    except Exception as exc:  # rclpy raises several types for out-of-range and bad types
        raise ParameterError(f'parameter {name!r}: {exc}') from None
