"""Bags <-> recordings.

A bag is a rosbag2 directory (MCAP or sqlite3) in the node graph's layout
(``gmrt up --record``; messages of ``gmrt_msgs``, stamped in sim time).
What the doctor reads, and from where:

==================  ===============================  =====================================
signal              topic                            field
==================  ===============================  =====================================
V_tacho (V)         plant/measurement                tacho_a
I_a (A)             plant/measurement                current_a + current_b
V_cmd (V)           drive/state                      v_cmd (cmd A)
encoder (rad)       plant/encoder                    encoder_angle (at the 10 Hz ticks)
theta_ref (rad)     command/reference                position
demand (V)          drive/applied_demand             demand (or position_loop/demand)
test_input (V)      command/test_input               samples (chunks; sample i at stamp + i dt)
==================  ===============================  =====================================

From the bag's custom data the doctor takes only what says how the test was
run: ``scenario`` (YAML) -> the test input's and the reference's specs, the
initial condition, the controller; ``doctor`` (JSON) -> the test kind. It
never reads the parameter set (``params``) or the scenario's ``overrides``:
those are the model, and the model is what is being diagnosed.

:func:`write_recording` writes a recording in the same layout (the bench's
recordings; a DAQ recording converted for the doctor), atomically: under a
temporary name renamed into place when complete.
"""
from __future__ import annotations

import functools
import json
import math
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np
import yaml

from gmrt_common import yamlio

from .recording import Recording, RecordingError, POSITION_TESTS, TEST_KINDS

__all__ = ['read_recording', 'recording_from_graph', 'write_recording', 'typestore', 'TOPICS', 'kind_from_spec']

TOPICS = {
    'measurement': 'plant/measurement',
    'encoder': 'plant/encoder',
    'drive_state': 'drive/state',
    'reference': 'command/reference',
    'test_input': 'command/test_input',
    'applied': 'drive/applied_demand',
    'demand': 'position_loop/demand',
    'wind': 'wind/torque',
}
MSG = {
    TOPICS['measurement']: 'gmrt_msgs/msg/Measurement',
    TOPICS['encoder']: 'gmrt_msgs/msg/Measurement',
    TOPICS['drive_state']: 'gmrt_msgs/msg/DriveState',
    TOPICS['reference']: 'gmrt_msgs/msg/Reference',
    TOPICS['test_input']: 'gmrt_msgs/msg/TestInput',
    TOPICS['applied']: 'gmrt_msgs/msg/AppliedDemand',
    TOPICS['demand']: 'gmrt_msgs/msg/Demand',
    TOPICS['wind']: 'gmrt_msgs/msg/WindTorque',
}


def _msg_dir() -> Path:
    """Where the gmrt_msgs .msg files are: the installed share directory, else the source tree."""
    cands = []
    try:
        from ament_index_python.packages import get_package_share_directory
        cands.append(Path(get_package_share_directory('gmrt_msgs')) / 'msg')
    except Exception:   # noqa: BLE001 - not installed
        pass
    cands.append(Path(__file__).resolve().parents[3] / 'gmrt_msgs' / 'msg')
    for d in cands:
        if (d / 'Measurement.msg').exists():
            return d
    return cands[-1]


@functools.lru_cache(maxsize=1)
def typestore():
    """rosbags typestore: ROS 2 Jazzy types plus gmrt_msgs (from the .msg files)."""
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore
    ts = get_typestore(Stores.ROS2_JAZZY)
    types: dict = {}
    d = _msg_dir()
    for f in sorted(f for f in d.glob('*.msg') if f.exists()):
        types.update(get_types_from_msg(f.read_text(), f'gmrt_msgs/msg/{f.stem}'))
    if not any(k.endswith('/Measurement') for k in types):
        raise RecordingError(f'the gmrt_msgs message definitions are not available (looked in {d})')
    ts.register(types)
    return ts


# ------------------------------------------------------------------ reading
def _custom_data(path: Path) -> dict:
    meta = path / 'metadata.yaml' if path.is_dir() else None
    if meta is None or not meta.exists():
        return {}
    try:
        doc = yamlio.safe_load(meta.read_text()) or {}
    except yaml.YAMLError:
        return {}
    info = doc.get('rosbag2_bagfile_information', {}) or {}
    return dict(info.get('custom_data', {}) or {})


def kind_from_spec(controller: str | None, test_spec: dict | None, ref_spec: dict | None,
                   motor_only: bool = False) -> str | None:
    """The seed test a scenario's command specs describe (None when they do not say)."""
    tk = (test_spec or {}).get('kind')
    rk = (ref_spec or {}).get('kind')
    if controller == 'position_loop' or (tk in (None, 'zero') and rk in ('step', 'ramp')):
        return {'step': 'position_step', 'ramp': 'position_ramp'}.get(rk)
    if tk in (None, 'zero'):
        return None
    if tk == 'velocity_step':
        return 'motor_velocity_step' if motor_only else 'velocity_step'
    return {'log_sweep': 'log_sweep', 'sine': 'sine', 'prbs': 'prbs'}.get(tk, 'composite')


def _uniform_dedupe(t: np.ndarray, cols: dict) -> tuple[np.ndarray, dict]:
    """Sort by stamp and drop repeated stamps (a topic published at two rates)."""
    order = np.argsort(t, kind='stable')
    t = t[order]
    keep = np.r_[True, np.diff(t) > 1e-9]
    return t[keep], {k: np.asarray(v)[order][keep] for k, v in cols.items()}


def _on_grid(t: np.ndarray, cols: dict) -> tuple[np.ndarray, dict]:
    """Keep the samples on the topic's dominant uniform grid (drive/state is published at
    the state rate and again at every tick; the tick samples fall on the state grid)."""
    if t.size < 3:
        return t, cols
    dt = float(np.median(np.diff(t)))
    k = np.round((t - t[0]) / dt)
    on = np.abs((t - t[0]) - k * dt) < 1e-3 * dt
    return t[on], {n: v[on] for n, v in cols.items()}


def _graph_names(topics: list[str], path) -> dict[str, str]:
    """{bag topic: graph topic} for the topics the doctor reads: '/plant/measurement', 'plant/measurement'
    or a namespaced '/az/plant/measurement'. Two namespaces of one topic are refused (one axis per run)."""
    out: dict[str, str] = {}
    found: dict[str, list[str]] = {}
    for topic in topics:
        bare = topic.lstrip('/')
        key = next((k for k in MSG if bare == k or bare.endswith('/' + k)), None)
        if key is not None:
            out[topic] = key
            found.setdefault(key, []).append(topic)
    for key, ts in found.items():
        if len(ts) > 1:
            raise RecordingError(f'{path}: topic {key} is recorded under {len(ts)} names ({", ".join(ts)}); '
                                 f'the doctor diagnoses one axis at a time: record (or filter) one namespace')
    return out


def read_recording(path: str | os.PathLike, kind: str | None = None, motor_only: bool = False) -> Recording:
    """Read a bag into a validated :class:`Recording`; `kind` overrides the test kind."""
    path = Path(path)
    if not path.exists():
        raise RecordingError(f'{path}: no such recording')
    try:
        from rosbags.highlevel import AnyReader
    except ImportError as exc:       # pragma: no cover
        raise RecordingError(f'cannot read bags: rosbags is not installed ({exc})') from None
    custom = _custom_data(path)
    scenario = {}
    if custom.get('scenario'):
        try:
            scenario = yamlio.safe_load(custom['scenario']) or {}
        except yaml.YAMLError:
            scenario = {}
    doctor = {}
    if custom.get('doctor'):
        try:
            doctor = json.loads(custom['doctor'])
        except ValueError:
            doctor = {}
    rows: dict[str, list] = {}
    try:
        with AnyReader([path], default_typestore=typestore()) as reader:
            names = _graph_names([c.topic for c in reader.connections], path)
            want = [c for c in reader.connections if c.topic in names]
            for conn, t_ns, raw in reader.messages(connections=want):
                msg = reader.deserialize(raw, conn.msgtype)
                st = msg.header.stamp
                rows.setdefault(names[conn.topic], []).append((st.sec + st.nanosec * 1e-9, msg))
    except RecordingError:
        raise
    except Exception as exc:  # noqa: BLE001 - rosbags raises many kinds on a broken bag
        raise RecordingError(f'{path}: not a readable bag ({type(exc).__name__}: {exc})') from None
    # header stamps must not run backwards in the order the bag holds the messages
    for topic, lst in rows.items():
        t = np.array([r[0] for r in lst])
        back = np.flatnonzero(np.diff(t) < -1e-9)
        if back.size:
            i = int(back[0])
            raise RecordingError(f'{path}: topic {topic}: time runs backwards at message {i + 1}: '
                                 f'stamp {t[i]:.6g} s then {t[i + 1]:.6g} s'
                                 + (f' ({back.size} places)' if back.size > 1 else ''))
    series = {}
    for topic, lst in rows.items():
        if topic == TOPICS['test_input']:
            continue
        t = np.array([r[0] for r in lst])
        cols = {f: np.array([float(getattr(r[1], f)) for r in lst]) for f in _FIELDS.get(topic, ())}
        for f in _TEXT_FIELDS.get(topic, ()):
            cols[f] = np.array([str(getattr(r[1], f, '')) for r in lst], dtype=object)
        series[topic] = (t, cols)
    chunks = [(r[0], float(r[1].dt), np.asarray(r[1].samples, dtype=float)) for r in rows.get(TOPICS['test_input'], [])]
    return _assemble(series, chunks, scenario, doctor, kind, motor_only, str(path), sorted(rows))


def recording_from_graph(result: dict, scenario: dict | None = None, kind: str | None = None,
                         motor_only: bool = False) -> Recording:
    """A :class:`Recording` from the in-process graph runner's result ({topic: {field: array}}),
    read exactly as :func:`read_recording` reads a bag of the same run; `scenario` is the
    scenario mapping (only its command specs, initial condition and controller are used)."""
    series = {}
    for topic, d in result.items():
        if topic in MSG and topic != TOPICS['test_input']:
            cols = {f: np.asarray(d[f], dtype=float) for f in _FIELDS.get(topic, ()) if f in d}
            cols.update({f: np.asarray(d[f], dtype=object) for f in _TEXT_FIELDS.get(topic, ()) if f in d})
            series[topic] = (np.asarray(d['t'], dtype=float), cols)
    chunks = []
    ti = result.get(TOPICS['test_input'])
    if ti is not None:
        for stamp, dt, samples in zip(ti['t'], ti['dt'], ti['samples']):
            chunks.append((float(stamp), float(dt), np.asarray(samples, dtype=float)))
    return _assemble(series, chunks, scenario or {}, {}, kind, motor_only, 'graph runner', sorted(result))


#: who produced the applied demand, and whether the drive was in a safe stop (the recording's own facts)
_TEXT_FIELDS = {TOPICS['applied']: ('controller',)}
_FIELDS = {
    TOPICS['measurement']: ('tacho_a', 'current_a', 'current_b'),
    TOPICS['encoder']: ('encoder_angle',),
    TOPICS['drive_state']: ('v_cmd',),
    TOPICS['reference']: ('position',),
    TOPICS['applied']: ('demand', 'safe_stop'),
    TOPICS['demand']: ('demand',),
    TOPICS['wind']: ('torque',),
}


def _assemble(series: dict, chunks: list, scenario: dict, doctor: dict, kind: str | None, motor_only: bool,
              source: str, topics_seen: list) -> Recording:
    """Map the graph's topics onto a Recording (see the module doc) and validate it."""

    def get(topic, *fields):
        v = series.get(topic)
        if v is None or not len(v[0]):
            return None, None
        return v[0], {f: v[1][f] for f in fields}

    rec_topics = {}
    t_meas, meas = get(TOPICS['measurement'], 'tacho_a', 'current_a', 'current_b')
    t_enc, enc = get(TOPICS['encoder'], 'encoder_angle')
    t_ds, ds = get(TOPICS['drive_state'], 'v_cmd')
    t_ref, ref = get(TOPICS['reference'], 'position')
    t_app, app = get(TOPICS['applied'], 'demand')
    applied_facts = series.get(TOPICS['applied'], (None, {}))[1]
    if t_app is None:
        t_app, app = get(TOPICS['demand'], 'demand')
        applied_facts = {}
    # time origin: the test starts at the first controller tick (sim time 0 in a graph bag)
    starts = [x[0] for x in (t_enc, t_ref, t_app) if x is not None and len(x)]
    if chunks:
        starts.append(min(c[0] for c in chunks))
    if starts:
        t0 = min(starts)
    elif t_meas is not None and t_meas.size > 1:
        t0 = t_meas[0] - float(np.median(np.diff(t_meas)))
    else:
        t0 = 0.0
    rec = Recording(kind='composite', meta={'source': source, 'topics': rec_topics, 'topics_in_bag': topics_seen})
    if t_meas is not None:
        t_meas, meas = _uniform_dedupe(t_meas - t0, meas)
        rec.t = t_meas
        rec.analog['V_tacho'] = meas['tacho_a']
        rec.analog['I_a'] = meas['current_a'] + meas['current_b']
        rec_topics.update({'V_tacho': f"{TOPICS['measurement']}.tacho_a",
                           'I_a': f"{TOPICS['measurement']}.current_a+current_b", 't': TOPICS['measurement']})
    if t_ds is not None:
        t_ds, ds = _on_grid(*_uniform_dedupe(t_ds - t0, ds))
        if rec.t is None:
            rec.t = t_ds
        rec.analog['V_cmd'] = ds['v_cmd']
        if not (t_ds.size == rec.t.size and np.allclose(t_ds, rec.t, atol=1e-7)):
            rec.analog_t['V_cmd'] = t_ds
        rec_topics['V_cmd'] = f"{TOPICS['drive_state']}.v_cmd"
    ticks = None
    for tt, cols, name, field in ((t_enc, enc, 'encoder', 'encoder_angle'), (t_ref, ref, 'theta_ref', 'position'),
                                  (t_app, app, 'demand', 'demand')):
        if tt is None:
            continue
        tt, cols = _uniform_dedupe(tt - t0, cols)
        if ticks is None:
            ticks = tt
        x = cols[field]
        if tt.size != ticks.size or not np.allclose(tt, ticks, atol=1e-6):
            x = np.interp(ticks, tt, x) if tt.size > 1 else np.full(ticks.size, x[0])
        setattr(rec, name, x)
        rec_topics[name] = {'encoder': f"{TOPICS['encoder']}.encoder_angle",
                            'theta_ref': f"{TOPICS['reference']}.position",
                            'demand': 'drive/applied_demand.demand'}[name]
    rec.t_tick = ticks
    if ticks is not None and t_app is not None and ('controller' in applied_facts or 'safe_stop' in applied_facts):
        ta, facts = _uniform_dedupe(t_app - t0, {k: v for k, v in applied_facts.items() if k in ('controller', 'safe_stop')})
        j = np.clip(np.searchsorted(ta, ticks + 1e-6, side='right') - 1, 0, ta.size - 1)
        if 'controller' in facts:
            rec.meta['controllers'] = [str(c) for c in facts['controller'][j]]
        if 'safe_stop' in facts:
            n_ss = int(np.sum(np.asarray(facts['safe_stop'], dtype=float)[j] > 0.5))
            if n_ss:
                rec.meta['safe_stop_ticks'] = n_ss
    t_w, w = get(TOPICS['wind'], 'torque')
    if t_w is not None:        # a measured disturbance: replayed as recorded, held per sample
        rec.t_wind, cols = _uniform_dedupe(t_w - t0, w)
        rec.wind = cols['torque']
        rec_topics['wind'] = f"{TOPICS['wind']}.torque"
    if chunks:
        ts = [stamp - t0 + dt * np.arange(s.size) for stamp, dt, s in sorted(chunks, key=lambda c: c[0])]
        us = [s for _, _, s in sorted(chunks, key=lambda c: c[0])]
        t_in, cols = _uniform_dedupe(np.concatenate(ts), {'u': np.concatenate(us)})
        rec.test_input = cols['u']
        if not (rec.t is not None and t_in.size == rec.t.size and np.allclose(t_in, rec.t, atol=1e-7)):
            rec.t_input = t_in
        rec_topics['test_input'] = f"{TOPICS['test_input']}.samples"
    # how the test was run (never the model)
    ctrl = scenario.get('controller')
    tspec = scenario.get('test_input') if isinstance(scenario.get('test_input'), dict) else None
    rspec = scenario.get('reference') if isinstance(scenario.get('reference'), dict) else None
    if tspec and tspec.get('kind') not in (None, 'zero'):
        rec.meta['test_input_spec'] = tspec
    if rspec:
        rec.meta['reference_spec'] = rspec
    if scenario.get('initial') in ('rest', 'tracking'):
        rec.meta['initial'] = scenario['initial']
    k = kind or doctor.get('test_kind') or kind_from_spec(ctrl, tspec, rspec, motor_only)
    if k is None:
        k = _infer_kind(rec, motor_only)
    if k not in TEST_KINDS:
        raise RecordingError(f"{source}: unknown test kind {k!r}; expected one of {', '.join(TEST_KINDS)}")
    rec.kind = k
    if rec.kind in POSITION_TESTS:
        rec.test_input = None          # the test input is zero in a position-loop test
        rec.t_input = None
    try:
        rec.validate()
    except RecordingError as exc:
        raise RecordingError(f'{source}: {exc}\n  topics in the bag: {", ".join(topics_seen) or "none"}') from None
    return rec


def _infer_kind(rec: Recording, motor_only: bool) -> str:
    if rec.test_input is not None and np.max(np.abs(rec.test_input)) > 1e-6:
        return 'composite'
    if rec.theta_ref is not None:
        d = np.diff(rec.theta_ref)
        if d.size and np.mean(np.abs(d) > 1e-12) > 0.5:
            return 'position_ramp'
        return 'position_step'
    return 'composite'


# ------------------------------------------------------------------ writing
def _stamp(ts, t: float):
    sec = math.floor(t + 1e-12)
    ns = int(round((t - sec) * 1e9))
    if ns >= 1_000_000_000:
        sec, ns = sec + 1, ns - 1_000_000_000
    return ts.types['builtin_interfaces/msg/Time'](sec=int(sec), nanosec=int(ns))


def write_recording(rec: Recording, path: str | os.PathLike, description: str = '',
                    encoder_bits: int = 17) -> Path:
    """Write `rec` as a bag in the graph's layout (see the module doc), atomically.

    `encoder_bits` sets only the count field of the encoder messages (the angle is
    what the doctor reads).
    """
    from rosbags.rosbag2 import StoragePlugin, Writer
    path = Path(path)
    if path.exists():
        raise FileExistsError(f'{path} exists already')
    ts = typestore()
    tmp = Path(tempfile.mkdtemp(dir=path.parent, prefix=f'.{path.name}.'))
    shutil.rmtree(tmp)
    Header = ts.types['std_msgs/msg/Header']
    T = ts.types
    scen = {'name': rec.kind, 'description': description or f'{rec.kind} recording for the mismatch doctor',
            'duration': float(rec.duration), 'initial': rec.meta.get('initial', 'rest'),
            'controller': 'position_loop' if rec.loop == 'position' else 'none'}
    if rec.meta.get('test_input_spec'):
        scen['test_input'] = rec.meta['test_input_spec']
    if rec.meta.get('reference_spec'):
        scen['reference'] = rec.meta['reference_spec']
    try:
        w = Writer(tmp, version=9, storage_plugin=StoragePlugin.MCAP)
        w.set_custom_data('scenario', yaml.safe_dump(scen, sort_keys=False))
        w.set_custom_data('doctor', json.dumps({'test_kind': rec.kind, 'source': rec.meta.get('source', '')}))
        w.open()
        conns = {}

        def conn(topic):
            if topic not in conns:
                conns[topic] = w.add_connection('/' + topic, MSG[topic], typestore=ts)   # fully qualified, as rosbag2
            return conns[topic]

        msgs = []          # (t, topic, msg)
        lsb = 2.0 * math.pi / (1 << encoder_bits)
        enc_at = None
        if rec.t_tick is not None and rec.encoder is not None:
            enc_at = lambda t: rec.encoder[max(int(np.searchsorted(rec.t_tick, t + 1e-9, 'right')) - 1, 0)]  # noqa: E731
        if rec.t is not None and ('V_tacho' in rec.analog or 'I_a' in rec.analog):
            tt = rec.times('V_tacho') if 'V_tacho' in rec.analog else rec.times('I_a')
            vt = rec.analog.get('V_tacho', np.zeros(tt.size))
            ia = rec.analog.get('I_a', np.zeros(tt.size))
            for i, t in enumerate(tt):
                e = float(enc_at(t)) if enc_at else 0.0
                msgs.append((t, TOPICS['measurement'], T['gmrt_msgs/msg/Measurement'](
                    header=Header(stamp=_stamp(ts, t), frame_id='doctor'), step=i, tacho_a=float(vt[i]), tacho_b=0.0,
                    current_a=float(ia[i]), current_b=0.0, encoder_counts=int(math.floor(e / lsb + 1e-9)),
                    encoder_angle=e, interlock=0)))
        if 'V_cmd' in rec.analog:
            tt = rec.times('V_cmd')
            for i, t in enumerate(tt):
                msgs.append((t, TOPICS['drive_state'], T['gmrt_msgs/msg/DriveState'](
                    header=Header(stamp=_stamp(ts, t), frame_id='doctor'), step=i, demand=0.0,
                    v_cmd=float(rec.analog['V_cmd'][i]), e_a=0.0, i_a=0.0, v5=0.0, v6=0.0, w=0.0, z=0.0,
                    clamped=False, saturated=False, safe_stop=False)))
        if rec.t_tick is not None:
            for j, t in enumerate(rec.t_tick):
                if rec.encoder is not None:
                    e = float(rec.encoder[j])
                    msgs.append((t, TOPICS['encoder'], T['gmrt_msgs/msg/Measurement'](
                        header=Header(stamp=_stamp(ts, t), frame_id='doctor'), step=j, tacho_a=0.0, tacho_b=0.0,
                        current_a=0.0, current_b=0.0, encoder_counts=int(math.floor(e / lsb + 1e-9)),
                        encoder_angle=e, interlock=0)))
                if rec.theta_ref is not None:
                    msgs.append((t, TOPICS['reference'], T['gmrt_msgs/msg/Reference'](
                        header=Header(stamp=_stamp(ts, t), frame_id='doctor'), tick=j,
                        position=float(rec.theta_ref[j]))))
                if rec.demand is not None and rec.loop == 'position':
                    msgs.append((t, TOPICS['applied'], T['gmrt_msgs/msg/AppliedDemand'](
                        header=Header(stamp=_stamp(ts, t), frame_id='doctor'), tick=j, demand=float(rec.demand[j]),
                        controller='position_loop', safe_stop=False, fault=False, rejected=0)))
        if rec.test_input is not None:
            ti = rec.times('test_input')
            dt = float(np.median(np.diff(ti)))
            per = max(1, int(round(0.1 / dt)))
            for j, s in enumerate(range(0, ti.size, per)):
                chunk = rec.test_input[s:s + per]
                msgs.append((ti[s], TOPICS['test_input'], T['gmrt_msgs/msg/TestInput'](
                    header=Header(stamp=_stamp(ts, ti[s]), frame_id='doctor'), tick=j, dt=dt,
                    samples=np.asarray(chunk, dtype=np.float64))))
        msgs.sort(key=lambda m: m[0])
        for t, topic, msg in msgs:
            c = conn(topic)
            st = msg.header.stamp
            w.write(c, int(st.sec) * 1_000_000_000 + int(st.nanosec), ts.serialize_cdr(msg, MSG[topic]))
        w.close()
        # rosbags names the storage file after the directory: give it the final name
        inner = tmp / f'{tmp.name}.mcap'
        if inner.exists():
            final_inner = tmp / f'{path.name}.mcap'
            inner.rename(final_inner)
            meta = tmp / 'metadata.yaml'
            meta.write_text(meta.read_text().replace(inner.name, final_inner.name))
        os.replace(tmp, path)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return path
