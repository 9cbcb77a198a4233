"""Stop signals reach a node however its main thread is busy (gmrt_common.startup)."""
import os
import signal
import subprocess
import sys

import pytest

from gmrt_common.domain import reserve

PRELUDE = r'''
import sys
sys.argv[0] = '/prefix/lib/pkg/x'           # as the node's executable
from gmrt_common.startup import mark_started, quiet_interrupt, spinning
quiet_interrupt('x')
import os, signal, time
'''

WHILE_LOADING = PRELUDE + r'''
try:                                         # a library that catches everything, just as the signal lands
    os.kill(os.getpid(), signal.SIG{sig})
    time.sleep(2.0)
except BaseException:
    pass
time.sleep(60)
print('not stopped')
'''

WHILE_SPINNING = PRELUDE + r'''
import rclpy
from rclpy.signals import SignalHandlerOptions
rclpy.init(signal_handler_options=SignalHandlerOptions.NO)      # as run_node does when guarded
mark_started()
with spinning():
    try:
        os.kill(os.getpid(), signal.SIG{sig})
        time.sleep(2.0)
    except BaseException:                    # the KeyboardInterrupt swallowed: the context still ends
        pass
    t0 = time.monotonic()
    while rclpy.ok() and time.monotonic() - t0 < 60:
        time.sleep(0.02)
print('context ok' if rclpy.ok() else 'context shut down', flush=True)
'''

SECOND_SIGNAL = PRELUDE + r'''
import rclpy
from rclpy.signals import SignalHandlerOptions
rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
mark_started()
os.kill(os.getpid(), signal.SIGINT)          # not spinning: the context ends, the main thread goes on
time.sleep(1.0)
print('stopping', flush=True)
os.kill(os.getpid(), signal.SIG{sig})        # a cleanup that takes too long: the second one ends it
time.sleep(60)
print('not stopped')
'''

NOT_THE_EXECUTABLE = r'''
import types
node_module = types.ModuleType('pkg.x_node')   # a node module imported (a test, the gmrt command), not run
exec("from gmrt_common.startup import quiet_interrupt\nquiet_interrupt('x')", node_module.__dict__)
import signal
print(sorted(int(s) for s in signal.pthread_sigmask(signal.SIG_BLOCK, [])))
'''


def _run(code: str) -> subprocess.CompletedProcess:
    lock = reserve(None, 'test_startup')          # a ROS domain of its own
    try:
        env = dict(os.environ, ROS_DOMAIN_ID=str(lock.domain))
        return subprocess.run([sys.executable, '-c', code], capture_output=True, text=True, timeout=120, env=env)
    finally:
        lock.release()


def test_a_ctrl_c_while_loading_ends_the_node_with_130_even_if_swallowed():
    p = _run(WHILE_LOADING.replace('{sig}', 'INT'))
    assert p.returncode == 130, p
    assert p.stderr.strip() == '[x] interrupted while starting' and 'not stopped' not in p.stdout, p


def test_a_sigterm_while_loading_ends_the_node_as_sigterm_does():
    p = _run(WHILE_LOADING.replace('{sig}', 'TERM'))
    assert p.returncode == -signal.SIGTERM and p.stderr == '', p


@pytest.mark.parametrize('sig', ['INT', 'TERM'])
def test_a_stop_signal_while_spinning_shuts_the_context_down_even_if_swallowed(sig):
    pytest.importorskip('rclpy')
    p = _run(WHILE_SPINNING.replace('{sig}', sig))
    assert p.returncode == 0, p
    assert 'context shut down' in p.stdout and 'Traceback' not in p.stderr, p


def test_a_process_that_only_imports_a_node_module_keeps_its_signals():
    p = _run(NOT_THE_EXECUTABLE)
    assert p.returncode == 0 and p.stdout.strip() == '[]', p


@pytest.mark.parametrize('sig, rc', [('INT', 130), ('TERM', -signal.SIGTERM)])
def test_a_second_signal_while_stopping_ends_the_node_at_once(sig, rc):
    pytest.importorskip('rclpy')
    p = _run(SECOND_SIGNAL.replace('{sig}', sig))
    assert p.returncode == rc and 'stopping' in p.stdout and 'not stopped' not in p.stdout, p
    assert f'[x] SIG{sig} again while stopping: exiting now' in p.stderr, p


def test_a_ctrl_c_still_ends_the_node_when_its_stderr_is_a_closed_pipe():
    """`ros2 run ... |& head`: head has gone; the message cannot be written, the stop must still happen."""
    r, w = os.pipe()
    os.close(r)
    lock = reserve(None, 'test_startup')
    try:
        env = dict(os.environ, ROS_DOMAIN_ID=str(lock.domain))
        p = subprocess.run([sys.executable, '-c', WHILE_LOADING.replace('{sig}', 'INT')], stdout=subprocess.PIPE,
                           stderr=w, text=True, timeout=120, env=env)
    finally:
        os.close(w)
        lock.release()
    assert p.returncode == 130 and 'not stopped' not in p.stdout, p
