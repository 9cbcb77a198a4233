"""Shared fixtures: the repository's config directory."""
import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]


@pytest.fixture(scope='session')
def config_dir() -> Path:
    return ROOT / 'config'


@pytest.fixture(scope='session')
def azimuth(config_dir):
    from gmrt_common.params import load_params
    return load_params(config_dir / 'azimuth.yaml')


os.environ.setdefault('GMRT_ROOT', str(ROOT))
os.environ.setdefault('MPLBACKEND', 'Agg')
