"""Bags of the graph: rosbags typestore with gmrt_msgs, the writer, readers, recovery.

A bag is a rosbag2 directory (MCAP by default, sqlite3 on request) written
with rosbags; every message is logged at its header stamp (sim time), and the
metadata's custom data holds ``scenario`` (YAML), ``params`` (the full
parameter set, YAML), ``version`` (project version), ``graph`` (rates, mode,
node list) and ``status`` (how the recording ended). The bag is written under a
temporary name (``BAG.partial``) and renamed when it is closed, so a bag path
that exists is a finished, readable bag. If the recording process itself was
killed (SIGKILL), :func:`recover` rebuilds a bag from the partial MCAP file's
complete chunks.
"""
from __future__ import annotations

import functools
import json
import os
import shutil
import struct
import subprocess
from pathlib import Path
from typing import Any, Iterable

import numpy as np
import yaml

__all__ = ['typestore', 'GMRT_TYPES', 'BagWriter', 'read_bag', 'bag_custom_data', 'recover', 'project_version',
           'header_stamp_ns', 'MSG_TYPES', 'msg_type', 'qualified', 'msg_class']

#: ROS message type (rosbags name) per graph topic
MSG_TYPES = {
    'plant/measurement': 'gmrt_msgs/msg/Measurement',
    'plant/encoder': 'gmrt_msgs/msg/Measurement',
    'plant/state': 'gmrt_msgs/msg/PlantState',
    'plant/status': 'gmrt_msgs/msg/Status',
    'drive/current': 'gmrt_msgs/msg/DriveCurrent',
    'drive/state': 'gmrt_msgs/msg/DriveState',
    'drive/applied_demand': 'gmrt_msgs/msg/AppliedDemand',
    'drive/status': 'gmrt_msgs/msg/Status',
    'command/reference': 'gmrt_msgs/msg/Reference',
    'command/test_input': 'gmrt_msgs/msg/TestInput',
    'command/status': 'gmrt_msgs/msg/Status',
    'wind/torque': 'gmrt_msgs/msg/WindTorque',
    'wind/status': 'gmrt_msgs/msg/Status',
    'position_loop/demand': 'gmrt_msgs/msg/Demand',
    'position_loop/status': 'gmrt_msgs/msg/Status',
    'lqg/demand': 'gmrt_msgs/msg/Demand',
    'lqg/status': 'gmrt_msgs/msg/Status',
    '/clock': 'rosgraph_msgs/msg/Clock',
    '/events': 'gmrt_msgs/msg/Event',
}


def msg_type(topic: str) -> str:
    """The type of a graph topic, an outside controller's <name>/demand and <name>/status included."""
    if topic in MSG_TYPES:
        return MSG_TYPES[topic]
    if topic.endswith('/demand'):
        return 'gmrt_msgs/msg/Demand'
    if topic.endswith('/status'):
        return 'gmrt_msgs/msg/Status'
    raise KeyError(f'{topic}: not a topic of the graph')


def _msg_dir() -> Path:
    try:
        from ament_index_python.packages import get_package_share_directory
        d = Path(get_package_share_directory('gmrt_msgs')) / 'msg'
        if d.is_dir():
            return d
    except Exception:   # noqa: BLE001 - fall back to the source tree
        pass
    return Path(__file__).resolve().parents[2] / 'gmrt_msgs' / 'msg'


@functools.lru_cache(maxsize=1)
def GMRT_TYPES() -> dict:
    """The gmrt_msgs definitions for rosbags (from the .msg files the build installed)."""
    from rosbags.typesys import get_types_from_msg
    types: dict = {}
    for f in sorted(f for f in _msg_dir().glob('*.msg') if f.exists()):
        types.update(get_types_from_msg(f.read_text(), f'gmrt_msgs/msg/{f.stem}'))
    return types


@functools.lru_cache(maxsize=1)
def typestore():
    """rosbags typestore: ROS 2 Jazzy types plus gmrt_msgs."""
    from rosbags.typesys import Stores, get_typestore
    ts = get_typestore(Stores.ROS2_JAZZY)
    ts.register(GMRT_TYPES())
    return ts


def project_version() -> str:
    """Package version and, in a git checkout, the commit (with '+dirty' for local changes)."""
    version = '0.1.0'
    root = Path(os.environ.get('GMRT_ROOT', Path(__file__).resolve().parents[3]))
    try:
        rev = subprocess.run(['git', '-C', str(root), 'describe', '--always', '--dirty'], capture_output=True,
                             text=True, timeout=5).stdout.strip()
        if rev:
            version += f'+{rev}'
    except (OSError, subprocess.SubprocessError):
        pass
    return version


def header_stamp_ns(raw: bytes) -> int:
    """Header stamp (ns) of a CDR-serialised message that starts with std_msgs/Header or a Time
    (rosgraph_msgs/Clock): bytes 4..12 after the encapsulation header."""
    little = raw[1] == 1
    sec, nsec = struct.unpack('<iI' if little else '>iI', raw[4:12])
    return sec * 1_000_000_000 + nsec


def msg_class(type_name: str):
    """The rclpy message class of a ROS type name ('gmrt_msgs/msg/Measurement')."""
    import importlib
    pkg, _, cls = type_name.split('/')
    return getattr(importlib.import_module(f'{pkg}.msg'), cls)


def qualified(topic: str) -> str:
    """The fully qualified name of a graph topic ('plant/measurement' -> '/plant/measurement')."""
    return topic if topic.startswith('/') else '/' + topic


class BagWriter:
    """A rosbags writer that finishes under its final name only when closed."""

    def __init__(self, path: str | Path, storage: str = 'mcap', custom: dict[str, str] | None = None):
        from rosbags.rosbag2 import StoragePlugin, Writer
        self.path = Path(path)
        if self.path.exists():
            raise FileExistsError(f'{self.path} exists already; choose another bag name')
        self.partial = self.path.with_name(self.path.name + '.partial')
        if self.partial.exists():
            shutil.rmtree(self.partial)
        plugin = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}[storage]
        self.writer = Writer(self.partial, version=9, storage_plugin=plugin)
        for k, v in (custom or {}).items():
            self.writer.set_custom_data(k, v)
        self.writer.open()
        self.conns: dict[str, Any] = {}
        self.counts: dict[str, int] = {}
        self.storage = storage
        self.closed = False

    def add_topic(self, topic: str, msgtype: str) -> None:
        """Add `topic` (stored fully qualified, '/plant/measurement', as rosbag2 stores it)."""
        self.conns[topic] = self.writer.add_connection(qualified(topic), msgtype, typestore=typestore())
        self.counts[topic] = 0

    def write(self, topic: str, raw: bytes, t_ns: int | None = None) -> None:
        if self.closed:
            return
        self.writer.write(self.conns[topic], header_stamp_ns(raw) if t_ns is None else t_ns, raw)
        self.counts[topic] += 1

    def set_custom(self, key: str, value: str) -> None:
        self.writer.set_custom_data(key, value)

    def close(self) -> Path:
        if self.closed:
            return self.path
        self.closed = True
        self.writer.close()
        # rosbags names the storage file after the directory: rename both
        inner = self.partial / f'{self.partial.name}.{self.storage if self.storage == "mcap" else "db3"}'
        final_inner = self.partial / f'{self.path.name}.{"mcap" if self.storage == "mcap" else "db3"}'
        meta = self.partial / 'metadata.yaml'
        if inner.exists():
            inner.rename(final_inner)
            text = meta.read_text().replace(inner.name, final_inner.name)
            meta.write_text(text)
        os.replace(self.partial, self.path)
        return self.path


def bag_custom_data(path: str | Path) -> dict[str, str]:
    """The metadata's custom data (scenario, params, version, graph, status) of a bag."""
    from rosbags.rosbag2 import Reader
    with Reader(Path(path)) as r:
        return dict(r.storage.metadata.custom or {})


def _msg_fields(msg) -> dict:
    out = {}
    for name in msg.__dataclass_fields__:
        if name in ('header', '__msgtype__'):
            continue
        v = getattr(msg, name)
        out[name] = v
    return out


def read_bag(path: str | Path, topics: Iterable[str] | None = None) -> dict:
    """{topic: {field: array, 't': header stamp s}} of a bag, with rosbags' AnyReader."""
    from rosbags.highlevel import AnyReader
    want = set(topics) if topics is not None else None
    rows: dict[str, list] = {}
    with AnyReader([Path(path)], default_typestore=typestore()) as reader:
        conns = [c for c in reader.connections if want is None or c.topic.lstrip('/') in want
                 or c.topic in want]
        for conn, t_ns, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            topic = conn.topic.lstrip('/') if conn.topic != '/clock' else '/clock'
            if conn.msgtype.endswith('Clock'):
                rows.setdefault(topic, []).append({'t': t_ns / 1e9})
                continue
            d = _msg_fields(msg)
            hs = msg.header.stamp
            d['t'] = (hs.sec * 1_000_000_000 + hs.nanosec) / 1e9
            rows.setdefault(topic, []).append(d)
    out = {}
    for topic, lst in rows.items():
        lst.sort(key=lambda d: d['t'])
        cols = {}
        for k in lst[0]:
            vals = [d[k] for d in lst]
            if isinstance(vals[0], np.ndarray):
                try:
                    cols[k] = np.stack(vals)
                except ValueError:
                    cols[k] = np.array(vals, dtype=object)
            elif isinstance(vals[0], str):
                cols[k] = np.array(vals, dtype=object)
            elif isinstance(vals[0], (list, tuple)):
                cols[k] = np.array(vals, dtype=object)
            else:
                cols[k] = np.array(vals)
        out[topic] = cols
    return out


def recover(partial: str | Path, out: str | Path | None = None) -> Path:
    """Rebuild a finished bag from an unfinished one (recorder killed): every complete MCAP chunk.

    Reads the partial MCAP file record by record with the `mcap` library's stream
    reader until the file ends mid-record, and writes what it got as a new bag.
    """
    from mcap.exceptions import McapError
    from mcap.stream_reader import StreamReader
    from mcap.records import Channel, Message, Schema
    partial = Path(partial)
    files = sorted(partial.glob('*.mcap')) if partial.is_dir() else [partial]
    if not files:
        raise FileNotFoundError(f'no .mcap file in {partial}')
    out = Path(out) if out is not None else partial.with_name(partial.name.replace('.partial', '') + '.recovered')
    channels, schemas, msgs = {}, {}, []
    with open(files[0], 'rb') as fh:
        try:
            for rec in StreamReader(fh, skip_magic=False).records:
                if isinstance(rec, Schema):
                    schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    channels[rec.id] = rec
                elif isinstance(rec, Message):
                    msgs.append((rec.channel_id, rec.log_time, rec.data))
        except (McapError, EOFError, ValueError, struct.error):
            pass   # the file ends inside a record: keep what came before
    custom = {'status': 'recovered from an interrupted recording'}
    w = BagWriter(out, 'mcap', custom)
    for cid, ch in channels.items():
        w.add_topic(ch.topic, schemas[ch.schema_id].name)
    for cid, t, data in msgs:
        w.write(channels[cid].topic, data, t)
    w.close()
    return out


def custom_yaml(obj: Any) -> str:
    return yaml.safe_dump(obj, sort_keys=False, default_flow_style=False)


def custom_json(obj: Any) -> str:
    return json.dumps(obj)
