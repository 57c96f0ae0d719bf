"""bringup_monitor's counts: the mapper's own (from /diagnostics), never the readings received."""

from diagnostic_msgs.msg import DiagnosticArray
from occgrid_ism.nodes.bringup_monitor import BringupMonitor
from occgrid_ism.ros.diagnostics import fusion_status, FusionCounters
import pytest
from ros_helpers import ros_context
from std_msgs.msg import UInt64

pytestmark = pytest.mark.ros


def _counters():
    """Count what a robot's ring gives the mapper: fused readings, many misses, a few drops."""
    counters = FusionCounters(['tr_000', 'tof_030'])
    for _ in range(66):
        counters.count_fused('tr_000', 1e-4, 1, 2)
    for _ in range(60):
        counters.count_miss('tof_030')
    counters.count_dropped('tof_030', 'no_transform')
    counters.count_dropped('tr_000', 'off_map')
    return counters


def test_the_summary_counts_what_the_mapper_fused_not_what_it_received(capsys):
    counters = _counters()
    with ros_context() as (context, executor):
        monitor = BringupMonitor(context=context)
        monitor.report()
        progress = capsys.readouterr().err
        assert '?' not in progress and 'the simulation is running' in progress, progress
        monitor.on_received(UInt64(data=counters.received))
        monitor.on_done(UInt64(data=counters.received))
        other = fusion_status(FusionCounters(['x']), '/elsewhere/ism_mapper: fusion', 'x')
        monitor.on_diagnostics(DiagnosticArray(status=[other]))
        assert monitor.final_counts(executor, timeout=0.2) is None, "another mapper's counts"
        assert 'fused unknown' in monitor.counts_line(None)
        mine = fusion_status(counters, '/ism_mapper: fusion', '/ism_mapper')
        monitor.on_diagnostics(DiagnosticArray(status=[other, mine]))
        counts = monitor.final_counts(executor, timeout=0.2)
        line = monitor.counts_line(counts)
        monitor.report()
        progress = capsys.readouterr().err
        monitor.destroy_node()
    assert line == ('readings fused: 66 of 128 sent (60 misses not fused, 2 dropped: off_map 1, '
                    'no_transform 1)')
    assert 'mapper: 128 readings received (of 128 sent), 66 fused' in progress, progress
