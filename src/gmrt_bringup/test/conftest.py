"""ROS tests: each pytest session reserves a ROS domain of its own (a lock file held while the session runs,
:mod:`gmrt_common.domain`), so that two sessions on one machine - or a session and a user's graph - never
talk. `gmrt up` runs started by the tests reserve their own domains the same way (or take the session's
with --domain, to be reached by the test's ros2 calls)."""
import os

import pytest

from gmrt_common.domain import reserve

if 'GMRT_TEST_DOMAIN' in os.environ:
    _LOCK = reserve(int(os.environ['GMRT_TEST_DOMAIN']), 'pytest session (GMRT_TEST_DOMAIN)')
else:
    _LOCK = reserve(None, f'pytest session {os.getpid()}')
os.environ['ROS_DOMAIN_ID'] = str(_LOCK.domain)
os.environ.setdefault('MPLBACKEND', 'Agg')


@pytest.fixture(scope='session')
def ros_domain():
    return _LOCK.domain
