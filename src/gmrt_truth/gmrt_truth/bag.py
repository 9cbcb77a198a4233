"""A small MCAP bag writer for truth recordings, in the node graph's topic contract
(docs/node_graph.md, docs/doctor.md "Recordings"): gmrt_msgs messages registered in
rosbags' typestore from the installed .msg files, fully qualified topic names,
log time = header stamp (sim time), written under a temporary name and renamed
into place when complete.

Topics written: ``/plant/measurement`` (Measurement, DAQ rate: tacho A/B, the two
current-sense pins, the encoder reading at the sample), ``/plant/encoder``
(Measurement, servo ticks), ``/drive/state`` (DriveState: v_cmd, at the DAQ rate or
lower; the fields a DAQ does not see are 0), ``/drive/applied_demand`` (ticks),
``/command/reference`` (position-loop tests), ``/command/test_input`` (TestInput
chunks of the recorded samples, velocity-loop tests), ``/wind/torque`` (when the
wind is recorded). Custom data: ``scenario`` (how the test was run: name, duration,
initial condition, controller, and only sometimes the generator's spec) and
``doctor`` (the test kind). Never the parameters.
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

__all__ = ['write_bag', 'typestore', 'msg_dir']

MSGS = {
    'plant/measurement': 'gmrt_msgs/msg/Measurement',
    'plant/encoder': 'gmrt_msgs/msg/Measurement',
    'drive/state': 'gmrt_msgs/msg/DriveState',
    'drive/applied_demand': 'gmrt_msgs/msg/AppliedDemand',
    'command/reference': 'gmrt_msgs/msg/Reference',
    'command/test_input': 'gmrt_msgs/msg/TestInput',
    'wind/torque': 'gmrt_msgs/msg/WindTorque',
}


def msg_dir() -> Path:
    """The gmrt_msgs message definitions: the installed share directory, else the source tree."""
    try:
        from ament_index_python.packages import get_package_share_directory
        d = Path(get_package_share_directory('gmrt_msgs')) / 'msg'
        if (d / 'Measurement.msg').exists():
            return d
    except Exception:       # noqa: BLE001 - not installed: the source tree
        pass
    return Path(__file__).resolve().parents[2] / 'gmrt_msgs' / 'msg'


@functools.lru_cache(maxsize=1)
def typestore():
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore
    ts = get_typestore(Stores.ROS2_JAZZY)
    d = msg_dir()
    types = {}
    for f in sorted(d.glob('*.msg')):
        types.update(get_types_from_msg(f.read_text(), f'gmrt_msgs/msg/{f.stem}'))
    if 'gmrt_msgs/msg/Measurement' not in types:
        raise FileNotFoundError(f'the gmrt_msgs message definitions are not in {d}')
    ts.register(types)
    return ts


def _ns(t: float) -> int:
    return int(round(t * 1e9))


def write_bag(path: str | os.PathLike, rec: dict, scenario: dict, test_kind: str) -> Path:
    """Write the recording `rec` (see simulate.recording) to the bag `path`, atomically.

    Refuses to overwrite an existing path (FileExistsError).
    """
    from rosbags.rosbag2 import StoragePlugin, Writer
    path = Path(path)
    if path.exists():
        raise FileExistsError(f'{path} exists already; give a new bag path')
    path.parent.mkdir(parents=True, exist_ok=True)
    ts = typestore()
    T = ts.types
    Header, Time = T['std_msgs/msg/Header'], T['builtin_interfaces/msg/Time']
    # write into a private directory beside the target, under the final name (rosbags names the storage
    # file after its directory), then move it into place
    work = Path(tempfile.mkdtemp(dir=path.parent, prefix=f'.{path.name}.'))
    tmp = work / path.name
    frame = 'azimuth'

    def header(t):
        ns = _ns(t)
        return Header(stamp=Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000), frame_id=frame)

    msgs = []        # (ns, topic, msg)
    lsb = rec['encoder_lsb']
    t = rec['t']
    for i in range(t.size):
        e = float(rec['encoder_at_t'][i])
        msgs.append((_ns(t[i]), 'plant/measurement', T[MSGS['plant/measurement']](
            header=header(t[i]), step=i, tacho_a=float(rec['V_tacho'][i]), tacho_b=float(rec['V_tacho_b'][i]),
            current_a=float(rec['I_a_a'][i]), current_b=float(rec['I_a_b'][i]),
            encoder_counts=int(math.floor(e / lsb + 1e-6)), encoder_angle=e, interlock=0)))
    tv = rec['t_V_cmd']
    for i in range(tv.size):
        msgs.append((_ns(tv[i]), 'drive/state', T[MSGS['drive/state']](
            header=header(tv[i]), step=i, demand=0.0, v_cmd=float(rec['V_cmd'][i]), e_a=0.0, i_a=0.0, v5=0.0,
            v6=0.0, w=0.0, z=0.0, clamped=False, saturated=False, safe_stop=False)))
    ctrl = rec['controller']
    for j, tk in enumerate(rec['t_tick']):
        e = float(rec['encoder'][j])
        msgs.append((_ns(tk), 'plant/encoder', T[MSGS['plant/encoder']](
            header=header(tk), step=j, tacho_a=0.0, tacho_b=0.0, current_a=0.0, current_b=0.0,
            encoder_counts=int(math.floor(e / lsb + 1e-6)), encoder_angle=e, interlock=0)))
        msgs.append((_ns(tk), 'drive/applied_demand', T[MSGS['drive/applied_demand']](
            header=header(tk), tick=j, demand=float(rec['demand'][j]), controller=ctrl, safe_stop=False,
            fault=False, rejected=0, lateness=0.0, late=False)))
        if rec.get('theta_ref') is not None:
            msgs.append((_ns(tk), 'command/reference', T[MSGS['command/reference']](
                header=header(tk), tick=j, position=float(rec['theta_ref'][j]))))
    if rec.get('test_input') is not None:
        ti = rec['t']
        dt = float(ti[1] - ti[0])
        per = max(1, int(round(0.1 / dt)))
        for j, s in enumerate(range(0, ti.size, per)):
            msgs.append((_ns(ti[s]), 'command/test_input', T[MSGS['command/test_input']](
                header=header(ti[s]), tick=j, dt=dt, samples=np.asarray(rec['test_input'][s:s + per], dtype=np.float64))))
    if rec.get('wind') is not None:
        tw = rec['t_wind']
        hold = float(tw[1] - tw[0])
        for j in range(tw.size):
            msgs.append((_ns(tw[j]), 'wind/torque', T[MSGS['wind/torque']](
                header=header(tw[j]), index=j, duration=hold, torque=float(rec['wind'][j]),
                speed=float(rec['wind_speed'][j]))))
    msgs.sort(key=lambda m: m[0])
    try:
        w = Writer(tmp, version=9, storage_plugin=StoragePlugin.MCAP)
        w.set_custom_data('scenario', yaml.safe_dump(scenario, sort_keys=False))
        w.set_custom_data('doctor', json.dumps({'test_kind': test_kind, 'source': 'gmrt_truth'}))
        w.open()
        conns = {}
        for ns, topic, msg in msgs:
            if topic not in conns:
                conns[topic] = w.add_connection('/' + topic, MSGS[topic], typestore=ts)
            w.write(conns[topic], ns, ts.serialize_cdr(msg, MSGS[topic]))
        w.close()
        os.replace(tmp, path)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return path
