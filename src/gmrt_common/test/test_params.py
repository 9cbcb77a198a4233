"""Parameter files: every set loads; bad input fails naming the key and the file."""
import math

import pytest

from gmrt_common.axis_params import AxisParams
from gmrt_common.params import ParamError, load_params, read_params_file, replace, to_flat, write_params
from gmrt_common.schema import specs


def all_sets(config_dir):
    return sorted(p for p in config_dir.rglob('*.yaml') if 'scenarios' not in p.parts)


def test_every_parameter_set_loads(config_dir):
    files = all_sets(config_dir)
    assert {'azimuth.yaml', 'elevation.yaml'} <= {f.name for f in files}
    for f in files:
        p = load_params(f)
        assert isinstance(p, AxisParams)


def test_every_value_has_a_source_comment(config_dir):
    """Each leaf line of a parameter set carries a comment (its source or assumption)."""
    for f in all_sets(config_dir):
        for ln, line in enumerate(f.read_text().splitlines(), 1):
            s = line.strip()
            if not s or s.startswith('#') or s.endswith(':') or s.startswith('/**') or 'ros__parameters' in s:
                continue
            key = s.split(':')[0]
            if key in ('enabled', 'load', 'motors', 'axis'):
                continue
            assert '#' in s, f'{f}:{ln}: value without a source comment: {s}'


def _write(tmp_path, text):
    f = tmp_path / 'bad.yaml'
    f.write_text(text)
    return f


def _mutate(config_dir, tmp_path, old, new):
    text = (config_dir / 'azimuth.yaml').read_text()
    assert old in text
    return _write(tmp_path, text.replace(old, new, 1))


def test_missing_key_is_named(config_dir, tmp_path):
    f = _mutate(config_dir, tmp_path, '      R_m: 1.828', '      #R_m: 1.828')
    with pytest.raises(ParamError) as e:
        load_params(f)
    assert "missing key 'motor.R_m'" in str(e.value) and str(f) in str(e.value)


def test_misspelled_key_suggests_the_right_one(config_dir, tmp_path):
    f = _mutate(config_dir, tmp_path, '      R_m: 1.828', '      R_n: 1.828')
    with pytest.raises(ParamError) as e:
        load_params(f)
    msg = str(e.value)
    assert "unknown key 'motor.R_n'" in msg and "did you mean 'motor.R_m'" in msg and str(f) in msg
    assert 'missing' not in msg and '\n' not in msg    # one line: the suggestion covers the missing key


@pytest.mark.parametrize('value', ['.nan', '.inf', '-.inf'])
def test_non_finite_value_is_refused(config_dir, tmp_path, value):
    f = _mutate(config_dir, tmp_path, '      J_g: 3.5', f'      J_g: {value}')
    with pytest.raises(ParamError) as e:
        load_params(f)
    assert "'mechanics.J_g'" in str(e.value) and 'not finite' in str(e.value)


def test_out_of_range_value_is_refused(config_dir, tmp_path):
    f = _mutate(config_dir, tmp_path, '      R_m: 1.828', '      R_m: -1.828')
    with pytest.raises(ParamError) as e:
        load_params(f)
    assert "'motor.R_m'" in str(e.value) and 'below the allowed range' in str(e.value)


def test_wrong_type_and_bad_choice_are_refused(config_dir, tmp_path):
    f = _mutate(config_dir, tmp_path, '        enabled: true\n        T_c', '        enabled: 1\n        T_c')
    with pytest.raises(ParamError, match='effects.coulomb_friction.enabled'):
        load_params(f)
    f = _mutate(config_dir, tmp_path, '      load: antenna', '      load: dish')
    with pytest.raises(ParamError, match="sim.load.*expected one of antenna, motor_only"):
        load_params(f)


def test_cross_field_rule(config_dir, tmp_path):
    f = _mutate(config_dir, tmp_path, '        T_s: 1.165', '        T_s: 0.5')
    with pytest.raises(ParamError, match='T_s.*below T_c'):
        load_params(f)


def test_not_a_params_file(tmp_path):
    with pytest.raises(ParamError, match='ros__parameters'):
        load_params(_write(tmp_path, 'motor:\n  R_m: 1\n'))
    with pytest.raises(ParamError, match='not valid YAML'):
        load_params(_write(tmp_path, '/**: [\n'))
    with pytest.raises(ParamError, match='no such parameter file'):
        load_params(tmp_path / 'nope.yaml')


def test_write_round_trip_and_replace(azimuth, tmp_path):
    out = tmp_path / 'sub' / 'copy.yaml'
    q = replace(azimuth, {'motor.R_m': 2.5})
    write_params(q, out, header='copy', comments={'motor.R_m': 'fitted'})
    back = load_params(out)
    assert back == q and back.motor.R_m == 2.5
    assert 'R_m: 2.5  # fitted' in out.read_text()
    assert not list(out.parent.glob('.*.tmp'))
    with pytest.raises(ParamError, match="did you mean 'motor.R_m'"):
        replace(azimuth, {'motor.Rm': 1.0})
    with pytest.raises(ParamError, match='motor.R_m'):
        replace(azimuth, {'motor.R_m': math.nan})


def test_schema_covers_the_file_exactly(config_dir):
    flat = read_params_file(config_dir / 'azimuth.yaml')
    assert set(flat) == set(specs(AxisParams))
    assert set(to_flat(load_params(config_dir / 'azimuth.yaml'))) == set(flat)
