"""Code style: ament_flake8 over the package, tests, benchmarks and scripts."""

import os
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.mark.flake8
@pytest.mark.linter
def test_flake8():
    # A process of its own: flake8 forks workers, and forking a process in which other tests
    # started DDS threads can deadlock.
    done = subprocess.run([sys.executable, '-c', 'import sys; from ament_flake8.main import main;'
                           ' sys.exit(main(sys.argv[1:]))', 'occgrid_ism', 'test', 'bench',
                           'scripts', 'launch', 'setup.py'], cwd=ROOT, capture_output=True,
                          text=True, timeout=110)
    assert done.returncode == 0, 'code style errors / warnings:\n' + done.stdout + done.stderr
