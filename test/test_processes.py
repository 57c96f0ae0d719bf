"""The installed executables as processes: bad parameters exit 1, SIGINT exits 0."""

import os
import signal
import subprocess
import time

from ament_index_python.packages import get_package_prefix
import pytest

pytestmark = pytest.mark.process


def _exe(name):
    return os.path.join(get_package_prefix('occgrid_ism'), 'lib', 'occgrid_ism', name)


@pytest.mark.parametrize('content, needle', [
    ('ism_mapper:\n  ros__parameters:\n    ism: fancy\n    sensors:\n      names: [a]\n'
     '      a: {pose: [0.0, 0.0, 0.0]}\n', "'ism'"),
    ('ism_mapper:\n  ros__parameters:\n    prior: 2.0\n', 'prior'),
    ('ism_mapper:\n  ros__parameters:\n    sensors:\n      names: [a]\n', 'sensors.a'),
])
def test_bad_parameter_file_exits_1_naming_the_parameter(tmp_path, content, needle):
    params = tmp_path / 'bad.yaml'
    params.write_text(content)
    done = subprocess.run([_exe('ism_mapper'), '--ros-args', '--params-file', str(params)],
                          capture_output=True, text=True, timeout=30)
    assert done.returncode == 1, done.stderr
    assert needle in done.stderr + done.stdout


@pytest.mark.parametrize('name, args', [
    ('ism_mapper', ['-p', 'sensors.names:=[a]', '-p', 'sensors.a.pose:=[0.0, 0.0, 0.0]']),
    ('scan_simulator', []),
])
def test_sigint_exits_0(name, args):
    proc = subprocess.Popen([_exe(name), '--ros-args'] + args, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        time.sleep(2.0)
        assert proc.poll() is None, proc.stdout.read()
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=15) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
