"""gmrt_common.cli_numbers: a numeric option in range passes unchanged; anything else is one InputError line."""
import math

import pytest

from gmrt_common.cli_numbers import number, rule
from gmrt_common.errors import InputError


@pytest.mark.parametrize('value, kw, text', [
    (math.nan, dict(gt=0, le=3600, unit='s'), '--x must be a number in (0, 3600] s, got nan'),
    (math.inf, dict(gt=0), '--x must be a number > 0, got inf'),
    (-math.inf, dict(), '--x must be a finite number, got -inf'),
    (-5.0, dict(gt=0, le=10), '--x must be a number in (0, 10], got -5'),
    (0.0, dict(gt=0, unit='Hz'), '--x must be a number > 0 Hz, got 0'),
    (11, dict(ge=0, lt=10), '--x must be a number in [0, 10), got 11'),
    (0, dict(ge=1, integer=True), '--x must be an integer >= 1, got 0'),
    (1.5, dict(ge=1, integer=True), '--x must be an integer >= 1, got 1.5'),
    (math.nan, dict(unit='V', note='0: none'), '--x must be a finite number of V (0: none), got nan'),
    ('abc', dict(gt=0), "--x must be a number > 0, got 'abc'"),
    (5.0, dict(le=1), '--x must be a number <= 1, got 5'),
])
def test_a_bad_number_is_one_line_naming_the_option_and_range(value, kw, text):
    with pytest.raises(InputError) as exc:
        number('--x', value, **kw)
    assert str(exc.value) == text
    assert '\n' not in str(exc.value)


@pytest.mark.parametrize('value, kw', [(1.0, dict(gt=0)), (0, dict(ge=0)), (10, dict(gt=0, le=10)), (3, dict(ge=1, integer=True)),
                                       (-2.5, dict()), (None, dict(gt=0))])
def test_a_good_number_passes_unchanged(value, kw):
    assert number('--x', value, **kw) is value


def test_none_is_refused_when_the_option_needs_a_value():
    with pytest.raises(InputError):
        number('--x', None, gt=0, allow_none=False)


def test_rule_words():
    assert rule(gt=0, le=1e6, unit='s') == 'a number in (0, 1e+06] s'
    assert rule(ge=0, integer=True) == 'an integer >= 0'
