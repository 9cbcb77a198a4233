"""Fixtures shared by every test of the workspace: the repository's config directory and the
azimuth parameter set. Package test folders add their own conftest.py where they need more."""
import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent
os.environ.setdefault('GMRT_ROOT', str(ROOT))
os.environ.setdefault('MPLBACKEND', 'Agg')


@pytest.fixture(scope='session')
def config_dir() -> Path:
    return ROOT / 'config'


@pytest.fixture(scope='session')
def azimuth(config_dir):
    from gmrt_common.params import load_params
    return load_params(config_dir / 'azimuth.yaml')
