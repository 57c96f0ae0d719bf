"""How the package's long-running nodes run: until SIGINT/SIGTERM, exit 1 on a bad parameter."""

import signal

from occgrid_ism.ros.parameters import ParameterError
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

__all__ = ['run_node']


def _executor(kind):
    if kind == 'events':
        from rclpy.experimental import EventsExecutor
        return EventsExecutor()
    return SingleThreadedExecutor()


def run_node(make_node, name, args=None, done=None, finish=None):
    """
    Create a node and spin it until SIGINT, SIGTERM or ``done(node)``; return the exit code.

    rclpy's own signal handlers are off, so that a signal only asks the loop to stop and
    ``finish(node, executor, interrupted)`` still runs with the node alive (a last publication,
    a save); an integer it returns is the exit code (else 0).
    A :class:`ParameterError` at construction is logged as fatal and gives exit code 1. The
    executor is the one of the node's ``executor_kind`` (``single_threaded``, or ``events``:
    rclpy's EventsExecutor, experimental in Jazzy, which dispatches each message at a fraction
    of the single-threaded executor's cost, BENCHMARKS.md), if it has one.
    """
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = []
    signal.signal(signal.SIGINT, lambda *_: stop.append(1))
    signal.signal(signal.SIGTERM, lambda *_: stop.append(1))
    try:
        node = make_node()
    except ParameterError as exc:
        rclpy.logging.get_logger(name).fatal(str(exc))
        rclpy.try_shutdown()
        return 1
    executor = _executor(getattr(node, 'executor_kind', 'single_threaded'))
    executor.add_node(node)
    code = None
    try:
        while rclpy.ok() and not stop and not (done is not None and done(node)):
            executor.spin_once(timeout_sec=0.1)
        if finish is not None:
            code = finish(node, executor, bool(stop))
    except (KeyboardInterrupt, ExternalShutdownException):
        stop.append(1)
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0 if code is None else int(code)
