"""Numbers in params files and scenarios are read as ROS 2 reads them (YAML 1.2 floats)."""
import math

import pytest

from gmrt_common import yamlio
from gmrt_common.params import ParamError, load_params


def test_yaml12_floats():
    d = yamlio.safe_load('a: 1.4e7\nb: 3\nc: 1e-3\nd: .5\ne: 2.0\nf: 1.0e+3\ng: v1e3\nh: .inf\n')
    assert d == {'a': 1.4e7, 'b': 3, 'c': 1e-3, 'd': 0.5, 'e': 2.0, 'f': 1e3, 'g': 'v1e3', 'h': math.inf}
    assert isinstance(d['b'], int)


def test_params_file_with_exponent_without_dot(tmp_path, config_dir):
    text = (config_dir / 'azimuth.yaml').read_text().replace('J_uc: 10900000.0', 'J_uc: 1.09e7')
    assert 'J_uc: 1.09e7' in text
    f = tmp_path / 'az.yaml'
    f.write_text(text)
    assert load_params(f).mechanics.J_uc == pytest.approx(1.09e7)


def test_a_word_is_still_refused_with_the_key(tmp_path, config_dir):
    text = (config_dir / 'azimuth.yaml').read_text().replace('J_uc: 10900000.0', 'J_uc: 1.09e7x')
    f = tmp_path / 'az.yaml'
    f.write_text(text)
    with pytest.raises(ParamError, match='J_uc'):
        load_params(f)
