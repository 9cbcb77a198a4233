"""Shared fixtures: the repository's config directory and the parameter sets."""
import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]
os.environ.setdefault('GMRT_ROOT', str(ROOT))
os.environ.setdefault('MPLBACKEND', 'Agg')


@pytest.fixture(scope='session')
def config_dir() -> Path:
    return ROOT / 'config'


@pytest.fixture(scope='session')
def azimuth(config_dir):
    from gmrt_common.params import load_params
    return load_params(config_dir / 'azimuth.yaml')


@pytest.fixture(scope='session')
def p_az(azimuth):
    return azimuth


@pytest.fixture(scope='session')
def p_lqr(config_dir):
    from gmrt_common.params import load_params
    return load_params(config_dir / 'seed' / 'lqr.yaml')


@pytest.fixture(scope='session')
def p_lqtr(config_dir):
    from gmrt_common.params import load_params
    return load_params(config_dir / 'seed' / 'lqtr.yaml')
