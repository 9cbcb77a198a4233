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
import struct
import subprocess
from pathlib import Path
from typing import Any, Iterable

import numpy as np
import yaml

from gmrt_common.errors import InputError

__all__ = ['typestore', 'GMRT_TYPES', 'BagWriter', 'read_bag', 'bag_custom_data', 'recover', 'project_version',
           'header_stamp_ns', 'MSG_TYPES', 'msg_type', 'qualified', 'msg_class', 'BagError', 'resolve_bag',
           'recover_command', 'CUSTOM_SIDECAR']

#: the custom data of a bag being written, beside its storage file, so that :func:`recover` can restore it
#: after the recorder was killed (rosbags writes metadata.yaml only when the bag is closed)
CUSTOM_SIDECAR = 'gmrt_custom.yaml'


class BagError(InputError):
    """A bag cannot be used; the message is one line naming the bag and the fix."""


def recover_command(path: str | Path) -> str:
    """The command that rebuilds a bag from what an interrupted or cut-off recording holds."""
    return f'gmrt bag recover {path}'


def _is_storage_file(p: Path) -> bool:
    return p.suffix in ('.mcap', '.db3')


def resolve_bag(path: str | Path) -> Path:
    """The bag directory behind `path` (the directory, or its .mcap / .db3 file), checked to exist.

    Raises :class:`BagError` (one line with the fix) for a path that is not there,
    a recording still in progress or interrupted (BAG.partial), a file that is not
    a bag, or a directory without metadata.yaml.
    """
    if not str(path).strip():
        raise BagError('no bag given (an empty path); give the directory `gmrt up --record BAG` wrote')
    p = Path(path)
    partial = p.with_name(p.name + '.partial')
    if not p.exists():
        if partial.exists():
            raise BagError(f'{p}: not finished: {partial} is a recording still running or interrupted '
                           f'(recorder killed); when it has stopped, rebuild it with `{recover_command(partial)}`')
        raise BagError(f'{p}: no such bag (a bag is the directory `gmrt up --record BAG` writes)')
    if p.is_file():
        if _is_storage_file(p) and (p.parent / 'metadata.yaml').is_file():
            return p.parent
        if _is_storage_file(p):
            raise BagError(f'{p}: a storage file without the metadata.yaml of its bag directory beside it; '
                           f'give the bag directory that `gmrt up --record` wrote')
        raise BagError(f'{p}: not a bag (a directory with metadata.yaml and a .mcap or .db3 file, as '
                       f'`gmrt up --record BAG` writes)')
    if not (p / 'metadata.yaml').is_file():
        stores = sorted(x.name for x in p.iterdir() if _is_storage_file(x)) if os.access(p, os.R_OK) else []
        if stores:
            raise BagError(f'{p}: has {stores[0]} but no metadata.yaml: an interrupted recording; rebuild it with '
                           f'`{recover_command(p)}`')
        raise BagError(f'{p}: not a bag (no metadata.yaml; a bag is the directory `gmrt up --record BAG` writes)')
    return p


def _reader_problem(p: Path, exc: Exception) -> BagError:
    """One line for what rosbags / sqlite say about a damaged bag, with the fix."""
    text = str(exc).strip().splitlines()[0].rstrip('.') if str(exc).strip() else type(exc).__name__
    if isinstance(exc, PermissionError):
        return BagError(f'{p}: permission denied reading the bag ({exc.filename or p}); check its permissions')
    damaged = any(w in text.lower() for w in ('magic', 'truncat', 'unexpected end', 'malformed', 'not a database',
                                             'corrupt', 'invalid', 'disk image', 'short read', 'crc'))
    if damaged:
        return BagError(f'{p}: the bag is damaged ({text}): the recording was cut off; rebuild what it holds with '
                        f'`{recover_command(p)}` (writes {p.name}.recovered)')
    if any(w in text.lower() for w in ('metadata key', 'could not load yaml')):
        return BagError(f'{p}: its metadata.yaml is not a rosbag2 one ({text}); rebuild it from the storage file '
                        f'with `{recover_command(p)}` (writes {p.name}.recovered)')
    return BagError(f'{p}: cannot read the bag ({text})')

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
        if self.partial.exists():      # an interrupted recording: recoverable, never overwritten
            raise FileExistsError(f'{self.partial} exists (an interrupted recording): rebuild it with '
                                  f'`{recover_command(self.partial)}` or remove it')
        self.path.parent.mkdir(parents=True, exist_ok=True)
        plugin = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}[storage]
        self.writer = Writer(self.partial, version=9, storage_plugin=plugin)
        self.custom = dict(custom or {})
        for k, v in self.custom.items():
            self.writer.set_custom_data(k, v)
        self.writer.open()
        self._write_sidecar()
        self.conns: dict[str, Any] = {}
        self.counts: dict[str, int] = {}
        self.storage = storage
        self.closed = False

    def add_topic(self, topic: str, msgtype: str) -> None:
        """Add `topic` (stored fully qualified, '/plant/measurement', as rosbag2 stores it)."""
        self.conns[topic] = self.writer.add_connection(qualified(topic), msgtype, typestore=typestore())
        self.counts[topic] = 0

    #: sim time (ns) between chunks written through to the file: a recorder killed with SIGKILL loses at
    #: most the last second of sim time (rosbags keeps a chunk in memory up to 1 MiB, minutes of a run);
    #: by the stamps, not the wall clock, so that a run's bag is the same bytes however fast it ran
    FLUSH_NS = 1_000_000_000

    def write(self, topic: str, raw: bytes, t_ns: int | None = None) -> None:
        if self.closed:
            return
        t = header_stamp_ns(raw) if t_ns is None else t_ns
        self.writer.write(self.conns[topic], t, raw)
        self.counts[topic] += 1
        if t >= getattr(self, '_next_flush', self.FLUSH_NS):
            self.flush()
            self._next_flush = (t // self.FLUSH_NS + 1) * self.FLUSH_NS

    def flush(self) -> None:
        """Write the pending MCAP chunk through to the file (a whole chunk :func:`recover` can read)."""
        st = getattr(self.writer, 'storage', None)
        chunk = getattr(st, 'chunk', None)
        if self.storage != 'mcap' or chunk is None or not hasattr(st, 'close_chunk') or not chunk.msgs:
            return
        st.close_chunk()
        st.bio.flush()

    def set_custom(self, key: str, value: str) -> None:
        self.writer.set_custom_data(key, value)
        self.custom[key] = value
        self._write_sidecar()

    def _write_sidecar(self) -> None:
        """The custom data beside the storage file while recording (for :func:`recover`)."""
        tmp = self.partial / (CUSTOM_SIDECAR + '.tmp')
        tmp.write_text(yaml.safe_dump(self.custom, sort_keys=False))
        os.replace(tmp, self.partial / CUSTOM_SIDECAR)

    def close(self) -> Path:
        if self.closed:
            return self.path
        self.closed = True
        self.writer.close()
        (self.partial / CUSTOM_SIDECAR).unlink(missing_ok=True)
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


def _metadata_custom(p: Path) -> dict[str, str]:
    """custom_data straight from metadata.yaml (readable even when the storage file is cut off)."""
    try:
        doc = yaml.safe_load((p / 'metadata.yaml').read_text())
        custom = doc['rosbag2_bagfile_information'].get('custom_data') or {}
        return {str(k): str(v) for k, v in custom.items()} if isinstance(custom, dict) else {}
    except (OSError, yaml.YAMLError, KeyError, TypeError, AttributeError, UnicodeDecodeError):
        return {}


def bag_custom_data(path: str | Path) -> dict[str, str]:
    """The metadata's custom data (scenario, params, version, graph, status) of a bag; BagError if unreadable."""
    from rosbags.rosbag2 import Reader
    p = resolve_bag(path)
    try:
        with Reader(p) as r:
            return dict(r.storage.metadata.custom or {})
    except Exception as exc:   # noqa: BLE001 - rosbags raises several kinds for a damaged bag
        raise _reader_problem(p, exc) from None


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
    p = resolve_bag(path)
    try:
        return _read_bag(p, topics)
    except BagError:
        raise
    except Exception as exc:   # noqa: BLE001 - rosbags / sqlite / deserialisation errors of a damaged bag
        raise _reader_problem(p, exc) from None


def _read_bag(path: Path, topics: Iterable[str] | None) -> dict:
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
    """Rebuild a finished bag from an unfinished or cut-off one: every complete record.

    `partial` is the BAG.partial directory of a killed recorder, a bag directory
    whose storage file was cut off, or the .mcap / .db3 file itself. An MCAP file is
    read record by record with the `mcap` library's stream reader until it ends
    mid-record; a sqlite3 file as far as its committed rows go. What was read is
    written as a new MCAP bag (default: BAG.recovered beside it) with the original
    custom data (scenario, params: from metadata.yaml or the recorder's sidecar)
    and a ``status`` saying how far the recording got.
    """
    partial = Path(partial)
    if not partial.exists():
        raise BagError(f'{partial}: no such bag or recording to recover')
    bagdir = partial if partial.is_dir() else partial.parent
    files = sorted(bagdir.glob('*.mcap')) + sorted(bagdir.glob('*.db3')) if partial.is_dir() else [partial]
    if not files or files[0].suffix not in ('.mcap', '.db3'):
        raise BagError(f'{partial}: no .mcap or .db3 file to recover')
    out = Path(out) if out is not None else bagdir.with_name(bagdir.name.removesuffix('.partial') + '.recovered')
    if out.exists():
        raise BagError(f'{out} exists already; give another output with --out')
    channels, schemas, msgs = (_mcap_records if files[0].suffix == '.mcap' else _sqlite_records)(files[0])
    if not msgs:
        raise BagError(f'{files[0]}: no complete message to recover (the file ends inside its first chunk)')
    custom = _metadata_custom(bagdir) or _sidecar_custom(bagdir)
    clock = [cid for cid, (topic, _) in channels.items() if topic == '/clock']
    # how far sim time got: the last /clock message (the last message of any topic when no /clock was recorded)
    last = max([t for cid, t, _ in msgs if cid in clock] or [t for _, t, _ in msgs])
    custom['status'] = custom_yaml({'ended': f'recovered from an interrupted recording ({len(msgs)} messages)',
                                    'sim_time': last / 1e9}).strip()
    w = BagWriter(out, 'mcap', custom)
    for cid, (topic, sid) in channels.items():
        w.add_topic(topic, schemas[sid])
    for cid, t, data in msgs:
        if cid in channels:
            w.write(channels[cid][0], data, t)
    w.close()
    return out


def _mcap_records(path: Path) -> tuple[dict, dict, list]:
    """({channel id: (topic, schema id)}, {schema id: type}, [(channel id, log time, data)]) of an MCAP
    file, up to where it ends mid-record."""
    from mcap.exceptions import McapError
    from mcap.records import Channel, Message, Schema
    from mcap.stream_reader import StreamReader
    channels, schemas, msgs = {}, {}, []
    with open(path, 'rb') as fh:
        try:
            for rec in StreamReader(fh, skip_magic=False).records:
                if isinstance(rec, Schema):
                    schemas[rec.id] = rec.name
                elif isinstance(rec, Channel):
                    channels[rec.id] = (rec.topic, rec.schema_id)
                elif isinstance(rec, Message):
                    msgs.append((rec.channel_id, rec.log_time, rec.data))
        except (McapError, EOFError, ValueError, struct.error):
            pass   # the file ends inside a record: keep what came before
    return channels, schemas, msgs


def _sqlite_records(db: Path) -> tuple[dict, dict, list]:
    """The same for a rosbag2 sqlite3 file, as far as its committed rows go."""
    import sqlite3
    try:
        con = sqlite3.connect(f'file:{db}?mode=ro', uri=True)
        try:
            topics = con.execute('SELECT id, name, type FROM topics').fetchall()
            msgs = con.execute('SELECT topic_id, timestamp, data FROM messages ORDER BY timestamp').fetchall()
        finally:
            con.close()
    except sqlite3.Error as exc:
        raise BagError(f'{db}: cannot read the sqlite3 file ({exc})') from None
    return ({i: (name, i) for i, name, _ in topics}, {i: mtype for i, _, mtype in topics},
            [(i, int(t), bytes(d)) for i, t, d in msgs])


def _sidecar_custom(bagdir: Path) -> dict[str, str]:
    try:
        doc = yaml.safe_load((bagdir / CUSTOM_SIDECAR).read_text())
        return {str(k): str(v) for k, v in doc.items()} if isinstance(doc, dict) else {}
    except (OSError, yaml.YAMLError, UnicodeDecodeError):
        return {}


def custom_yaml(obj: Any) -> str:
    return yaml.safe_dump(obj, sort_keys=False, default_flow_style=False)


def custom_json(obj: Any) -> str:
    return json.dumps(obj)


def _message(ts, type_name: str, values: dict, t_ns: int, frame: str):
    """A rosbags message of `type_name` from `values` (missing fields: zero, empty), stamped t_ns."""
    _, fields = ts.fielddefs[type_name]
    kw = {}
    time_cls = ts.types['builtin_interfaces/msg/Time']
    for name, (node, sub) in fields:
        if name == 'header':
            kw[name] = ts.types['std_msgs/msg/Header'](stamp=time_cls(sec=t_ns // 1_000_000_000,
                                                                      nanosec=t_ns % 1_000_000_000), frame_id=frame)
        elif name == 'clock':
            kw[name] = time_cls(sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000)
        elif node.name == 'SEQUENCE':
            v = values.get(name)
            kind = sub[0][1][0]
            kw[name] = (np.asarray(v if v is not None else [], dtype=np.float64) if kind.startswith('float')
                        else list(v) if v is not None else [])
        else:
            kind = sub[0]
            v = values.get(name)
            if kind == 'string':
                kw[name] = '' if v is None else str(v)
            elif kind == 'bool':
                kw[name] = bool(v) if v is not None else False
            elif kind.startswith('float'):
                kw[name] = float(v) if v is not None else 0.0
            else:
                kw[name] = int(v) if v is not None else 0
    return ts.types[type_name](**kw)


def write_graph_bag(path: str | Path, result: dict, sc, storage: str = 'mcap') -> Path:
    """Write an in-process graph run (:class:`gmrt_sim.graph_runner.GraphRunner` result) as the bag
    `gmrt up --record` would have written for scenario `sc` (same topics, stamps and custom data).

    The runner is bit-identical to the ROS graph, so such a bag replays bit-identically; tests use it
    to build bags (also damaged or hostile ones) without starting processes.
    """
    from gmrt_common.params import to_flat
    ts = typestore()
    custom = {'scenario': custom_yaml(sc.to_dict()), 'params': custom_yaml(to_flat(sc.params)),
              'version': project_version(),
              'graph': custom_yaml({'nodes': list(sc.graph.nodes), 'controllers': list(sc.graph.controllers),
                                    'mode': sc.graph.mode}),
              'status': custom_yaml({'ended': 'completed', 'sim_time': float(sc.duration)}).strip()}
    w = BagWriter(path, storage, custom)
    rows = []
    for topic, cols in result.items():
        mtype = MSG_TYPES.get(topic)
        if mtype is None:
            continue
        w.add_topic(topic, mtype)
        names = [k for k in cols if k != 't']
        for i, t in enumerate(cols['t']):
            t_ns = int(round(float(t) * 1e9))
            rows.append((t_ns, topic, mtype, {k: cols[k][i] for k in names}))
    if 'plant/state' in result:
        w.add_topic('/clock', MSG_TYPES['/clock'])
        rows += [(int(round(float(t) * 1e9)), '/clock', MSG_TYPES['/clock'], {}) for t in result['plant/state']['t']]
    rows.sort(key=lambda r: r[0])
    for t_ns, topic, mtype, values in rows:
        w.write(topic, ts.serialize_cdr(_message(ts, mtype, values, t_ns, sc.params.axis), mtype), t_ns)
    return w.close()
