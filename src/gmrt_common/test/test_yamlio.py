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


def test_a_key_given_twice_in_a_file_is_refused_naming_both_lines(tmp_path, config_dir):
    f = tmp_path / 'scenario.yaml'
    f.write_text('name: step\nduration: 10\nreference:\n  kind: step\n  kind: ramp\n')
    with pytest.raises(yamlio.YamlFileError, match=r"scenario.yaml: key 'kind' is given twice \(lines 4 and 5\)"):
        yamlio.load_file(f, 'scenario')
    # a parameter file too (rcl would keep one of the two without a word)
    text = (config_dir / 'azimuth.yaml').read_text()
    g = tmp_path / 'az.yaml'
    g.write_text(text.replace('J_uc: 10900000.0', 'J_uc: 10900000.0\n      J_uc: 2.0e7', 1))
    with pytest.raises(ParamError, match="key 'J_uc' is given twice"):
        load_params(g)
    # the same text in a string (a bag's stored scenario) still loads as PyYAML does
    assert yamlio.safe_load('a: 1\na: 2\n') == {'a': 2}
