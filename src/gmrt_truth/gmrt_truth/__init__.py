"""gmrt_truth: an independent truth generator for the mismatch doctor.

It simulates one GMRT azimuth axis with its own equations and numerics (the seed's
eq 2.1, 2.4-2.13 and 3.11 written in physical variables, integrated by a compiled
fixed-step RK4 with located mode switches; nothing of gmrt_sim, the stepping kernel
or the project's blocks), conceals effects in several physical forms each, records
the run the way a DAQ would, and writes an MCAP bag in the node graph's topic
contract for the doctor to diagnose blind. Only the parameter *values* come from the
project's config (``gmrt_common.params``).

API (stable; the doctor's bench calls exactly this)::

    import numpy as np
    import gmrt_truth
    from gmrt_truth.cases import draw_case, draw_bench, Case

    rng = np.random.default_rng(3)
    case = draw_case(rng, 'single', 'current_saturation', 'foldback')   # category, family=None, form=None
    truth = gmrt_truth.simulate_case(case, 'config/azimuth.yaml', 'out/case3')   # writes the bag, atomically
    cases = draw_bench(110, seed=0)          # the bench's fixed mix, stratified

* ``draw_case(rng, category, family=None, form=None) -> Case``: category is one of
  'single', 'none', 'two', 'out_of_library'. A :class:`~gmrt_truth.cases.Case` is a
  JSON-able dataclass (``to_json`` / ``from_json``): ``effects`` [{family, form,
  params, description}], ``test`` (kind, duration, specs, initial condition),
  ``daq`` (rate, noise, mains, skew, sample convention, offsets), ``seed``.
* ``simulate_case(case, config_path, bag_path, visibility=False) -> dict``, the truth
  (with ``visibility``: each effect's signature against the DAQ noise, :mod:`.visibility`)::

      {'category', 'effects': [{'family', 'form', 'description', 'where', 'doctor_form',
                                'physical': {name: value}, 'params': {...}}],
       'out_of_library': [same keys], 'test': {...}, 'test_kind': the doctor's kind,
       'daq': {...}, 'seed', 'bag', 'events', 'duration': simulated s,
       'seconds': wall s (simulation + recording + bag), 'simulation_seconds',
       'visibility_seconds': wall s of the signatures (with visibility)}

  ``physical`` is in the doctor's terms, measured on the truth: ``T_c`` (N m at the
  motor, load friction referred to it), ``width`` (rad at the bull gear),
  ``bandwidth_hz`` (the truth's closed current loop V_cmd -> I_a, velocity loop open,
  mechanics attached, -3 dB), ``I_max`` (A: where the limit acted), ``encoder_bits`` /
  ``lsb``, ``seconds``, ``parameter`` + ``deviation`` (relative), sensor ``gain`` /
  ``offset_V``.
* :data:`FAMILIES` (the doctor's effect names), :data:`FORMS` (family -> forms, with
  'out_of_library' as a family of its own), :func:`~gmrt_truth.cases.draw_bench`
  (N cases: :data:`~gmrt_truth.cases.BENCH_MIX` = 70 % single effects stratified over
  family x form, 10 % null, 10 % two effects of different families, 10 % out of
  library stratified over its forms).

Command line: ``python -m gmrt_truth --category single --family current_saturation
--form foldback --seed 3 --out BAG [--config F] [--figure PNG]`` writes a bag and
prints the truth JSON; ``python -m gmrt_truth figure --seed 3 ... --out PNG`` plots a
case's signals; ``python -m gmrt_truth list`` lists families and forms with ranges.
"""
from __future__ import annotations

from .effects import FAMILIES, FORMS, OUT_OF_LIBRARY
from .simulate import simulate_case
from .cases import BENCH_MIX, CATEGORIES, Case, draw_bench, draw_case

__all__ = ['FAMILIES', 'FORMS', 'OUT_OF_LIBRARY', 'simulate_case', 'draw_case', 'draw_bench', 'Case',
           'CATEGORIES', 'BENCH_MIX']
