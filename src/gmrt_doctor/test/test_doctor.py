"""The mismatch doctor: bad input, replay, outputs, and a small concealed-effect bench.

The bench here is small (8 cases, fixed seed) to keep the file under ~3
minutes on two cores; the figures over 44 cases are in docs/doctor.md.
"""
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from gmrt_common.params import load_params, replace


@pytest.fixture(scope='module', autouse=True)
def _one_blas_thread():
    from gmrt_doctor.threads import single_threaded_blas
    single_threaded_blas()


def _velocity_recording(n=600, dt=0.01):
    from gmrt_doctor.recording import Recording
    t = (np.arange(n) + 1) * dt
    return Recording(kind='velocity_step', t=t, analog={'V_tacho': np.sin(t), 'I_a': np.cos(t)},
                     test_input=(t > 1).astype(float), t_tick=np.arange(n // 10) * 0.1,
                     encoder=np.zeros(n // 10))


# ------------------------------------------------------------------ bad input
def test_missing_signal_is_named():
    from gmrt_doctor.recording import RecordingError
    rec = _velocity_recording()
    del rec.analog['V_tacho']
    with pytest.raises(RecordingError, match='V_tacho'):
        rec.validate()
    rec = _velocity_recording()
    rec.kind = 'position_step'
    with pytest.raises(RecordingError, match='theta_ref'):
        rec.validate()


def test_gap_backwards_nan_are_named():
    from gmrt_doctor.recording import RecordingError
    rec = _velocity_recording()
    rec.t = rec.t.copy()
    rec.t[300:] += 0.5                       # a 0.5 s gap
    with pytest.raises(RecordingError, match=r'gap of 0\.51 s .* t = 3 s'):
        rec.validate()
    rec = _velocity_recording()
    rec.t = rec.t.copy()
    rec.t[200] = rec.t[198]                  # time runs backwards
    with pytest.raises(RecordingError, match='time runs backwards'):
        rec.validate()
    rec = _velocity_recording()
    rec.analog['I_a'] = rec.analog['I_a'].copy()
    rec.analog['I_a'][123] = np.nan
    with pytest.raises(RecordingError, match=r'I_a: 1 NaN/inf value\(s\), the first at sample 123 at t = 1\.24 s'):
        rec.validate()
    rec = _velocity_recording()
    rec.encoder = rec.encoder.copy()
    rec.encoder[5] = np.inf
    with pytest.raises(RecordingError, match='encoder'):
        rec.validate()


def test_bag_without_needed_topics(tmp_path):
    from gmrt_doctor.bagio import read_recording, write_recording
    from gmrt_doctor.recording import RecordingError
    rec = _velocity_recording()
    rec.test_input = None                    # a velocity-loop test without its test input
    rec.kind = 'velocity_step'
    path = write_recording(rec, tmp_path / 'bag')
    with pytest.raises(RecordingError, match=r'test_input.*missing: test_input'):
        read_recording(path)
    with pytest.raises(RecordingError, match='no such recording'):
        read_recording(tmp_path / 'nothing-here')


def _gmrt(*args, cwd=None):
    env = dict(os.environ)
    return subprocess.run([sys.executable, '-m', 'gmrt_analysis.cli', *args], capture_output=True, text=True,
                          cwd=cwd, env=env, timeout=600)


def test_cli_refuses_bad_config_before_any_work(tmp_path):
    bad = tmp_path / 'bad.yaml'
    bad.write_text('/**:\n  ros__parameters:\n    axis: azimuth\n    motor: [1, 2\n')
    out = tmp_path / 'out'
    r = _gmrt('doctor', str(tmp_path / 'no-such-bag'), '--model', str(bad), '--out', str(out))
    assert r.returncode == 2
    assert 'model config refused' in r.stderr and 'not valid YAML' in r.stderr
    assert not out.exists()
    # parses, but a value is out of range: also refused, naming the key
    good = Path(os.environ['GMRT_ROOT']) / 'config' / 'azimuth.yaml'
    wrong = tmp_path / 'wrong.yaml'
    wrong.write_text(good.read_text().replace('R_m: 1.828', 'R_m: -1.828'))
    r = _gmrt('doctor', str(tmp_path / 'no-such-bag'), '--model', str(wrong), '--out', str(out))
    assert r.returncode == 2 and 'motor.R_m' in r.stderr
    assert not out.exists()
    # a good config and a missing recording
    r = _gmrt('doctor', str(tmp_path / 'no-such-bag'), '--model', str(good), '--out', str(out))
    assert r.returncode == 2 and 'no such recording' in r.stderr
    assert not out.exists()


# ------------------------------------------------------------------ replay and model family
def test_fast_model_family_is_exact(azimuth):
    from gmrt_doctor.replay import SimCache
    from gmrt_sim.analog import AnalogModel
    cache = SimCache()
    cache.get(azimuth)
    q = replace(azimuth, {'mechanics.J_uc': azimuth.mechanics.J_uc * 1.3, 'mechanics.K_gp': azimuth.mechanics.K_gp * 0.7,
                          'motor.R_m': 2.2, 'motor.K_t': 0.42, 'current_loop.forward_gain': 5.0})
    fast = cache.get(q).model
    full = AnalogModel.build(q)
    assert cache.fast_builds == 1
    for name in ('A', 'B', 'C', 'D', 'Phi', 'Gam'):
        a, b = getattr(fast, name), getattr(full, name)
        assert np.max(np.abs(a - b)) <= 1e-9 * np.max(np.abs(b))


def test_nominal_replay_reproduces_a_noise_free_recording(azimuth):
    """Replaying the truth's own inputs through the truth gives back the recording exactly
    (from the spec and from the samples)."""
    from gmrt_doctor.replay import Replayer
    from gmrt_doctor.signals import TESTS
    from gmrt_doctor.truth import synthesize
    rng = np.random.default_rng(0)
    rec = synthesize(azimuth, 'velocity_step', rng, noise_scale=0.0)
    rp = Replayer(rec, azimuth)
    pred = rp.run(azimuth)
    for n in ('V_tacho', 'I_a', 'V_cmd'):
        lsb = 2 * 200.0 / 2 ** 16
        assert np.max(np.abs(pred.analog[n] - rec.analog[n])) <= lsb
    assert 'spec' in rp.notes[0]
    rec.meta.pop('test_input_spec')
    rp = Replayer(rec, azimuth)
    assert 'samples (zoh)' in rp.notes[0]
    pred = rp.run(azimuth)
    assert np.sqrt(np.mean((pred.analog['V_tacho'] - rec.analog['V_tacho']) ** 2)) < 2e-3


# ------------------------------------------------------------------ outputs
@pytest.fixture(scope='module')
def friction_case(tmp_path_factory, azimuth):
    from gmrt_doctor.bagio import write_recording
    from gmrt_doctor.truth import draw_truth, synthesize
    d = tmp_path_factory.mktemp('doctor')
    rng = np.random.default_rng(7)
    truth = draw_truth(azimuth, 'coulomb_friction', rng)
    rec = synthesize(replace(azimuth, truth.changes), 'composite', rng)
    bag = write_recording(rec, d / 'friction')
    out = d / 'out'
    cfg = Path(os.environ['GMRT_ROOT']) / 'config' / 'azimuth.yaml'
    r = _gmrt('doctor', str(bag), '--model', str(cfg), '--out', str(out))
    return truth, r, out


def test_cli_outputs_complete_and_valid(friction_case):
    from gmrt_doctor.effects import CANDIDATES, library
    truth, r, out = friction_case
    assert r.returncode == 0, r.stderr
    assert 'verdict: coulomb_friction' in r.stdout
    assert sorted(os.listdir(out)) == ['diagnosis.json', 'model.yaml', 'report.html']   # no temporaries left
    js = json.loads((out / 'diagnosis.json').read_text())
    assert js['verdict'] == 'coulomb_friction'
    assert set(js) >= {'verdict', 'located', 'hypotheses'}
    hyps = js['hypotheses']
    assert [h['effect'] for h in hyps][0] == 'coulomb_friction'
    assert {h['effect'] for h in hyps} == set(CANDIDATES)
    for h in hyps:
        assert {'effect', 'params', 'nrmse_before', 'nrmse_after', 'heldout_nrmse_before',
                'heldout_nrmse_after', 'score'} <= set(h)
    # the best form of each family first, by held-out gain; every form of every family is listed
    reps = {}
    for h in hyps:
        reps.setdefault(h['effect'], h)
    gains = [h['heldout_gain'] for h in reps.values() if h['status'] == 'fitted']
    assert gains == sorted(gains, reverse=True)
    assert {(h['effect'], h['form']) for h in hyps} == {(c.family, c.form) for c in library()}
    assert js['effects'] and js['effects'][0]['effect'] == 'coulomb_friction'
    best = hyps[0]
    assert best['heldout_nrmse_after'] < 0.3 * best['heldout_nrmse_before']
    assert abs(best['params']['T_c'] - truth.magnitude) < 0.05 * truth.magnitude
    assert js['located']['mismatched_signals']
    # model.yaml: the input config with the fitted friction switched on; it loads
    p = load_params(out / 'model.yaml')
    assert p.effects.coulomb_friction.enabled
    assert p.effects.coulomb_friction.T_c == pytest.approx(best['params']['T_c'])
    text = (out / 'model.yaml').read_text()
    assert 'fitted by gmrt doctor (coulomb_friction, form' in text
    # report.html: self-contained, with the figures inlined
    page = (out / 'report.html').read_text()
    assert page.count('data:image/png;base64,') >= 4
    assert 'src="http' not in page and "href=\"http" not in page
    assert 'coulomb_friction' in page


def test_verdict_none_keeps_the_config(tmp_path, azimuth):
    from gmrt_doctor.diagnose import diagnose
    from gmrt_doctor.report import write_outputs
    from gmrt_doctor.truth import synthesize
    rec = synthesize(azimuth, 'velocity_step', np.random.default_rng(3))
    d = diagnose(rec, azimuth, jobs=2)
    assert d.verdict == 'none'
    files = write_outputs(d, tmp_path, 'config/azimuth.yaml', 'synthetic')
    assert load_params(files['model']) == azimuth
    assert json.loads(files['diagnosis'].read_text())['verdict'] == 'none'


def test_unexcited_effect_is_not_claimed(azimuth):
    """A small velocity step never reaches the current limit: current_saturation is not excited."""
    from gmrt_doctor.diagnose import diagnose
    from gmrt_doctor.effects import CommandClamp
    from gmrt_doctor.truth import synthesize
    truth = replace(azimuth, {'effects.current_saturation.I_max': 60.0})
    rec = synthesize(truth, 'velocity_step', np.random.default_rng(4))   # 1 V: peaks near 34 A
    d = diagnose(rec, azimuth, candidates=[CommandClamp()])
    h = d.hypotheses[0]
    assert d.verdict == 'none'
    assert not h.identifiable or not h.significant


# ------------------------------------------------------------------ the bench
@pytest.mark.timeout(1800)   # 8 diagnoses: 357 s on a quiet 2-core machine, over 600 s beside a bench
def test_small_bench_meets_the_targets_in_spirit():
    from gmrt_doctor.bench import run_bench
    cfg = str(Path(os.environ['GMRT_ROOT']) / 'config' / 'azimuth.yaml')
    s = run_bench(8, seed=5, config=cfg, jobs=2)
    rows = s['rows']
    assert len(rows) == 8
    eff = [r for r in rows if r['truth'] != 'none']
    assert s['top1_accuracy'] >= 0.8, [(r['truth'], r['verdict']) for r in rows]
    if s['null_none_rate'] is not None:
        assert s['null_none_rate'] == 1.0
    assert s['median_param_error'] <= 0.2
    assert s['median_heldout_ratio'] <= 0.3
    assert sum(sum(v.values()) for v in s['confusion'].values()) == 8
    assert eff


# ------------------------------------------------------------------ recordings of the node graph
def _graph_recording(overrides, scenario='velocity_step', **changes):
    import yaml
    from gmrt_doctor.bagio import recording_from_graph
    from gmrt_sim.graph_runner import GraphRunner
    from gmrt_sim.graph_scenario import scenario_from_dict
    root = Path(os.environ['GMRT_ROOT'])
    doc = yaml.safe_load((root / 'config' / 'scenarios' / f'{scenario}.yaml').read_text())
    doc['overrides'] = overrides
    doc.update(changes)
    res = GraphRunner(scenario_from_dict(doc, base=root / 'config' / 'scenarios')).run()
    # the doctor sees how the test was run, never the parameter set or the overrides
    return recording_from_graph(res, {k: v for k, v in doc.items() if k not in ('params', 'overrides')})


@pytest.mark.parametrize('overrides, verdict', [
    ({}, 'none'),
    ({'effects.coulomb_friction.T_c': 3.5, 'effects.coulomb_friction.T_s': 4.0}, 'coulomb_friction'),
    ({'effects.delay.enabled': True, 'effects.delay.seconds': 0.06}, 'delay'),
])
def test_noise_free_graph_recordings(azimuth, overrides, verdict):
    """A noise-free recording of the node graph differs from the batch simulator by its split
    loops (about 1 % of the current's rms): that is not a finding; a concealed effect is."""
    from gmrt_doctor.diagnose import diagnose
    rec = _graph_recording(overrides)
    d = diagnose(rec, azimuth, jobs=2)
    assert d.verdict == verdict, [(h.effect, h.notes) for h in d.hypotheses[:2]]


@pytest.mark.parametrize('overrides, verdict', [
    ({}, 'none'),
    ({'effects.coulomb_friction.T_c': 3.0, 'effects.coulomb_friction.T_s': 3.4}, 'coulomb_friction'),
])
def test_sidereal_track_in_gusts(azimuth, overrides, verdict):
    """A tracking recording with wind: the recorded wind/torque is a measured input and is replayed
    (ignoring it, the doctor called the gust response a torque-constant error)."""
    from gmrt_doctor.diagnose import diagnose
    rec = _graph_recording(overrides, 'sidereal_wind', duration=40.0)
    assert rec.kind == 'position_ramp' and rec.wind is not None and np.std(rec.wind) > 0
    d = diagnose(rec, azimuth, jobs=2)
    assert d.verdict == verdict, [(h.effect, h.notes) for h in d.hypotheses[:2]]
    assert d.nuisance['wind_samples'] == 'held'          # the graph's plant holds its wind node's samples
    if verdict != 'none':
        assert d.hypotheses[0].params['T_c'] == pytest.approx(3.0, rel=0.2)


def test_motor_only_velocity_step(config_dir):
    """The seed's section 2.2 bench test: motor alone, no antenna, no axis encoder."""
    from gmrt_doctor.diagnose import diagnose
    from gmrt_doctor.recording import RecordingError
    from gmrt_doctor.truth import synthesize
    pm = load_params(config_dir / 'seed' / 'motor_test.yaml')
    truth = replace(pm, {'effects.coulomb_friction.T_c': 2.5, 'effects.coulomb_friction.T_s': 3.2})
    rec = synthesize(truth, 'velocity_step', np.random.default_rng(1), kind='motor_velocity_step')
    d = diagnose(rec, pm, jobs=2)
    assert d.verdict == 'coulomb_friction'
    assert d.best.params['T_c'] == pytest.approx(2.5, rel=0.05)
    na = {h.effect for h in d.hypotheses if h.status == 'not_applicable'}
    assert na == {'backlash', 'inertia', 'stiffness', 'quantization'}   # no mesh, no structure, no encoder
    with pytest.raises(RecordingError, match='motor-only'):
        diagnose(rec, load_params(config_dir / 'azimuth.yaml'))


def test_bag_with_time_running_backwards(tmp_path):
    """Stamps that go backwards in the bag's own order are refused, naming the topic."""
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag2 import StoragePlugin, Writer
    from gmrt_doctor.bagio import read_recording, typestore, write_recording
    from gmrt_doctor.recording import RecordingError
    good = write_recording(_velocity_recording(), tmp_path / 'good')
    ts = typestore()
    bad = tmp_path / 'bad'
    w = Writer(bad, version=9, storage_plugin=StoragePlugin.MCAP)
    w.open()
    conns = {}
    with AnyReader([good], default_typestore=ts) as r:
        for k, (conn, t_ns, raw) in enumerate(r.messages()):
            if conn.topic not in conns:
                conns[conn.topic] = w.add_connection(conn.topic, conn.msgtype, typestore=ts)
            msg = r.deserialize(raw, conn.msgtype)
            if conn.topic.lstrip('/') == 'plant/measurement' and k == 400:
                msg.header.stamp.sec, msg.header.stamp.nanosec = 0, 5_000_000    # back to t = 0.005 s
            w.write(conns[conn.topic], t_ns, ts.serialize_cdr(msg, conn.msgtype))
    w.close()
    with pytest.raises(RecordingError, match=r'plant/measurement: time runs backwards'):
        read_recording(bad)


def _copy_bag(src, dst, rename):
    """Copy bag `src` to `dst`, topic names through `rename` (a topic may map to several names)."""
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag2 import StoragePlugin, Writer
    from gmrt_doctor.bagio import _custom_data, typestore
    ts = typestore()
    w = Writer(dst, version=9, storage_plugin=StoragePlugin.MCAP)
    for k, v in _custom_data(src).items():
        w.set_custom_data(k, v)
    w.open()
    conns = {}
    with AnyReader([src], default_typestore=ts) as r:
        for conn, t_ns, raw in r.messages():
            for name in rename(conn.topic):
                if name not in conns:
                    conns[name] = w.add_connection(name, conn.msgtype, typestore=ts)
                w.write(conns[name], t_ns, raw)
    w.close()


def test_namespaced_bag(tmp_path):
    """An axis recorded under a namespace (/az/plant/measurement) reads like the root one; two axes in
    one bag are refused, naming the topic and both names."""
    from gmrt_doctor.bagio import read_recording, write_recording
    from gmrt_doctor.recording import RecordingError
    good = write_recording(_velocity_recording(), tmp_path / 'good')
    _copy_bag(good, tmp_path / 'az', lambda t: ['/az' + t])
    a, b = read_recording(good), read_recording(tmp_path / 'az')
    assert a.kind == b.kind and np.array_equal(a.analog['V_tacho'], b.analog['V_tacho'])
    _copy_bag(good, tmp_path / 'two', lambda t: ['/az' + t, '/el' + t])
    with pytest.raises(RecordingError, match=r'topic plant/\w+ is recorded under 2 names \(/az/plant/\w+, /el/plant/\w+\)'):
        read_recording(tmp_path / 'two')


def test_bench_only_picks_cases_of_the_plan():
    from gmrt_doctor.bench import main, parse_only
    assert parse_only('3,5,10-12, 5', 110) == [3, 5, 10, 11, 12]
    for bad in ('3,x', '12-10', '110', '-1'):
        with pytest.raises(ValueError, match='--only'):
            parse_only(bad, 110)
    with pytest.raises(SystemExit) as e:
        main(['--cases', '10', '--only', '3-12'])
    assert e.value.code == 2


def test_bench_markdown_tables_from_rows():
    from gmrt_doctor.bench import markdown_independent, summarize_independent
    rows = [{'case': 0, 'category': 'single', 'truth': ['delay/tacho_feedback'], 'test': 'prbs', 'verdict': 'delay',
             'found': ['delay/tacho'], 'right': True, 'param_error': 0.01, 'seconds': 30.0},
            {'case': 1, 'category': 'none', 'truth': [], 'test': 'prbs', 'verdict': 'inertia',
             'found': ['inertia/motor'], 'right': False, 'seconds': 50.0},
            {'case': 2, 'category': 'two', 'truth': ['backlash/gearbox', 'delay/computation'], 'test': 'prbs',
             'verdict': 'backlash', 'found': ['backlash/mesh'], 'right': False, 'one_of_two': True, 'seconds': 90.0},
            {'case': 3, 'category': 'single', 'truth': ['backlash/bull_gear'], 'test': 'position_ramp',
             'verdict': 'none', 'found': [], 'right': False, 'seconds': 20.0,
             'visibility': {'backlash/bull_gear': 0.0}, 'visible': False}]
    s = summarize_independent(rows)
    assert s['top1_accuracy'] == 0.5 and s['top1_visible'] == 1.0 and s['invisible'] == [3]
    md = markdown_independent(s)
    assert '| `top1_accuracy` (single effects, all forms) | >= 0.95 | **0.50** (1 of 2) |' in md
    assert '| (top-1 over the visible ones, signature snr >= 5) | | 1.00 (1 of 1; invisible: 3) |' in md
    assert 'case 3 (position_ramp): backlash/bull_gear -> `none` [signature snr 0]' in md
    assert '**0.00** (0 of 1; one of the two found in 1 of 1)' in md
    assert '| delay | tacho_feedback 1/1 |' in md
    assert 'case 1 (prbs): null -> `inertia` (found inertia/motor)' in md
    assert '**40** (max 90; 1 process per diagnosis)' in md


def test_bench_partial_reads_the_kept_rows_only(tmp_path, capsys):
    """--partial: the figures over the cases a kept bench holds so far, nothing diagnosed, no lock taken."""
    import json
    from gmrt_doctor.bench import claim_dir, main
    rows = [{'seed': 3, 'n': 110, 'case': 0, 'category': 'single', 'truth': ['delay/tacho_feedback'], 'test': 'prbs',
             'verdict': 'delay', 'found': ['delay/tacho'], 'right': True, 'param_error': 0.01, 'seconds': 30.0},
            {'seed': 3, 'n': 110, 'case': 1, 'category': 'none', 'truth': [], 'test': 'prbs', 'verdict': 'none',
             'found': [], 'right': True, 'seconds': 50.0, 'doctor_jobs': 2},
            {'seed': 4, 'n': 110, 'case': 2, 'category': 'none', 'truth': [], 'test': 'prbs', 'verdict': 'none',
             'found': [], 'right': True, 'seconds': 50.0}]            # another seed's: not this bench's
    (tmp_path / 'rows.jsonl').write_text(''.join(json.dumps(r) + '\n' for r in rows))
    fd = claim_dir(tmp_path)                 # a bench still running on DIR does not stop a look at it
    try:
        assert main(['--cases', '110', '--seed', '3', '--keep', str(tmp_path), '--partial', '--markdown']) == 0
    finally:
        import os
        os.close(fd)
    out = capsys.readouterr().out
    assert '**1.00** (1 of 1)' in out and '1-2 processes per diagnosis' in out
    assert not list(tmp_path.glob('case*'))
    assert main(['--cases', '110', '--seed', '5', '--keep', str(tmp_path), '--partial']) == 2
    assert 'holds no case of --cases 110 --seed 5' in capsys.readouterr().err
    assert main(['--cases', '110', '--keep', str(tmp_path / 'nothing'), '--partial']) == 2
    assert 'no bench was kept' in capsys.readouterr().err


def test_two_benches_do_not_share_a_keep_dir(tmp_path, capsys):
    """A second doctor-bench on the --keep DIR of a running one is refused at once, naming it (the two
    remade each other's half-written cases and wrote each other's rows as errors)."""
    import os
    from gmrt_doctor.bench import BenchBusy, claim_dir, main
    fd = claim_dir(tmp_path)
    try:
        with pytest.raises(BenchBusy, match=f'in use by another gmrt doctor-bench \\(pid {os.getpid()}\\)'):
            claim_dir(tmp_path)
        assert main(['--cases', '2', '--keep', str(tmp_path), '--json']) == 2
        err = capsys.readouterr().err
        assert f'{tmp_path} is in use by another gmrt doctor-bench' in err and 'Traceback' not in err
        assert not (tmp_path / 'rows.jsonl').exists() and not list(tmp_path.glob('case*'))
    finally:
        os.close(fd)
    os.close(claim_dir(tmp_path))              # free again once the first is done
    (tmp_path / 'a_file').write_text('')
    assert main(['--cases', '2', '--keep', str(tmp_path / 'a_file')]) == 2
    assert '--keep' in capsys.readouterr().err
