"""A working shell on either path: `source scripts/env.sh`, and scripts/run.sh for `ros2 run`."""

import os
import signal
import subprocess

import pytest

pytestmark = pytest.mark.process

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
RUN = os.path.join(ROOT, 'scripts', 'run.sh')


def _other_domain():
    """Return a domain ID other than this test run's own: only the test's nodes are in it."""
    return (int(os.environ.get('ROS_DOMAIN_ID', '0')) + 37) % 100 + 1


def test_sourcing_env_sh_in_an_interactive_shell_sets_it_up_on_your_domain_id():
    domain = _other_domain()
    done = subprocess.run(['bash', '--norc', '-i', '-c',
                           f'source {ROOT}/scripts/env.sh && echo "id=$ROS_DOMAIN_ID" && '
                           'type -t occgrid_ism_run && python3 -c "import rclpy, tf2_msgs.msg" '
                           '&& echo imports'],
                          env=dict(os.environ, ROS_DOMAIN_ID=str(domain)), capture_output=True,
                          text=True, timeout=300, stdin=subprocess.DEVNULL)
    assert done.returncode == 0, done.stderr
    assert f'id={domain}\nfunction\nimports' in done.stdout, done.stdout
    assert f'ROS_DOMAIN_ID={domain} (yours)' in done.stderr, done.stderr
    assert 'occgrid_ism_run NAME' in done.stderr, done.stderr


def test_sourcing_env_sh_from_a_script_changes_nothing_until_the_bootstrap():
    """The scripts (test.sh, bringup.sh) source it without a terminal and bootstrap themselves."""
    done = subprocess.run(['bash', '-c', f'source {ROOT}/scripts/env.sh && '
                           'echo "id=${ROS_DOMAIN_ID-unset}"'],
                          env={k: v for k, v in os.environ.items() if k != 'ROS_DOMAIN_ID'},
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0 and done.stdout == 'id=unset\n', done.stdout + done.stderr
    assert done.stderr == ''


def test_run_sh_without_a_domain_id_uses_ros_default_and_says_so():
    env = {k: v for k, v in os.environ.items() if k != 'ROS_DOMAIN_ID'}
    done = subprocess.run([RUN, 'evaluate_map', '--help'], env=env, capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith('usage: evaluate_map'), done.stdout
    assert "ROS_DOMAIN_ID=0 (ROS's default" in done.stderr, done.stderr
    listing = subprocess.run([RUN], env=env, capture_output=True, text=True, timeout=300)
    assert listing.returncode == 0
    assert 'ism_mapper' in listing.stdout and 'map_from_bag' in listing.stdout, listing.stdout


def test_run_sh_starts_a_node_another_shell_on_the_same_domain_id_sees():
    from ros_helpers import spin_until
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    domain = _other_domain()
    namespace = f'/run_sh_test_{os.getpid()}'
    proc = subprocess.Popen([RUN, 'ism_mapper', '--ros-args', '-r', f'__ns:={namespace}', '-p',
                             'sensors.names:=[a]', '-p', 'sensors.a.pose:=[0.0, 0.0, 0.0]'],
                            env=dict(os.environ, ROS_DOMAIN_ID=str(domain)),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    context = Context()
    rclpy.init(context=context, domain_id=domain)
    try:
        node = rclpy.create_node('other_shell', context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        assert spin_until(executor, lambda: ('ism_mapper', namespace) in
                          node.get_node_names_and_namespaces(), timeout=90.0), \
            'the mapper run by run.sh is not on the ROS_DOMAIN_ID it was given'
        node.destroy_node()
        executor.shutdown()
    finally:
        rclpy.try_shutdown(context=context)
        proc.send_signal(signal.SIGINT)
        try:
            code = proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            code = None
        output = proc.stdout.read()
    assert code == 0, output
    assert f'ROS_DOMAIN_ID={domain} (yours)' in output, output
