"""gmrt_lqg fixtures: the seed's program parameter sets (config_dir and azimuth come from the root conftest)."""
import pytest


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
