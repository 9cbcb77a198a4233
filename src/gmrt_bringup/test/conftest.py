"""ROS tests: each pytest session gets its own ROS domain so that parallel sessions do not talk."""
import os

import pytest

if 'GMRT_TEST_DOMAIN' in os.environ:
    os.environ['ROS_DOMAIN_ID'] = os.environ['GMRT_TEST_DOMAIN']
else:
    os.environ['ROS_DOMAIN_ID'] = str(10 + os.getpid() % 90)   # 10..99; 0 stays for interactive use
os.environ.setdefault('MPLBACKEND', 'Agg')


@pytest.fixture(scope='session')
def ros_domain():
    return int(os.environ['ROS_DOMAIN_ID'])
