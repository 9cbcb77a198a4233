"""``gmrt doctor DIR --fleet``: every antenna's recording diagnosed, one sweep case each (gmrt_sweep).

DIR holds one recording per antenna: each sub-folder not starting with '.' is one, a bag
directory as ``gmrt doctor RECORDING`` reads it, and names its antenna. ``--model`` is one
params file for every antenna, or a folder holding ``<antenna>.yaml`` (or ``.yml``) for each
(the convention of ``gmrt study wind --antennas DIR``: one params file per antenna, named by
its stem). Each antenna is one case of the sweep (:func:`run_antenna`), diagnosed in one
process (the engine's workers are the parallelism) and written to ``OUT/<antenna>/`` as
``gmrt doctor`` writes it (diagnosis.json, model.yaml, report.html), into a temporary folder
renamed when whole. A recording the doctor refuses is its antenna's row, with the doctor's
one-line reason, and no folder; the other antennas are diagnosed all the same.

    OUT/<antenna>/   gmrt doctor's outputs, per antenna diagnosed
    OUT/fleet.json   per antenna: verdict, effects (params, units), explained share, seconds, error
    OUT/fleet.md     the fleet's table (Markdown)
    OUT/.sweep/      the sweep's rows (Parquet): the same command again resumes; a refused
                     antenna is tried again (its recording may have been mended)
"""
from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
from pathlib import Path

from gmrt_common.errors import InputError

__all__ = ['FleetError', 'recordings', 'antenna_models', 'fleet_sweep', 'run_antenna', 'summary', 'table',
           'markdown', 'clean', 'complete', 'SWEEP_DIR']

#: the sweep's folder inside OUT (hidden: it never meets an antenna's name)
SWEEP_DIR = '.sweep'
_RESERVED = ('fleet.json', 'fleet.md')


class FleetError(InputError):
    """A fleet that cannot be diagnosed at all (folder, model); the message names the file and the fix."""


def _is_bag(path: Path) -> bool:
    return (path / 'metadata.yaml').exists() or any(path.glob('*.mcap')) or any(path.glob('*.db3'))


def recordings(folder: str | os.PathLike) -> dict[str, Path]:
    """{antenna: recording folder} of the fleet folder, sorted by name."""
    folder = Path(folder)
    if not folder.is_dir():
        raise FleetError(f'--fleet {folder}: not a folder; give a folder holding one recording (bag directory) '
                         f'per antenna')
    subs = sorted(p for p in folder.iterdir() if p.is_dir() and not p.name.startswith('.'))
    if not subs and _is_bag(folder):
        raise FleetError(f'--fleet {folder}: this is one recording (a bag), not a folder of recordings; drop '
                         f'--fleet to diagnose it, or give the folder holding one recording per antenna')
    if not subs:
        raise FleetError(f'--fleet {folder}: no recordings in it; put one recording (bag directory) per antenna '
                         f'there, named for the antenna')
    bad = [p.name for p in subs if p.name in _RESERVED]
    if bad:
        raise FleetError(f'--fleet {folder / bad[0]}: the name {bad[0]!r} is the fleet summary\'s; rename the '
                         f'recording')
    return {p.name: p for p in subs}


def antenna_models(model: str | os.PathLike, names: dict[str, Path]) -> dict[str, str]:
    """{antenna: params file}: `model` for all, or `model`/<antenna>.yaml (.yml) each; every file parsed now."""
    from gmrt_common.params import load_params
    model = Path(model)
    if model.is_dir():
        out = {}
        for name, rec in names.items():
            found = [f for f in (model / f'{name}.yaml', model / f'{name}.yml') if f.is_file()]
            if not found:
                raise FleetError(f'--model {model}: no params file for the recording {rec} (expected '
                                 f'{model / (name + ".yaml")}); add one per antenna, or give one params file for all')
            if len(found) > 1:
                raise FleetError(f'--model {model}: two files give antenna {name!r} ({found[0].name}, '
                                 f'{found[1].name}); keep one')
            out[name] = str(found[0].resolve())
    else:
        out = {name: str(model.resolve()) for name in names}
    for f in sorted(set(out.values())):
        try:
            load_params(f)
        except InputError as exc:
            raise FleetError(f'model config refused: {exc}') from None
    return out


def fleet_sweep(recs: dict[str, Path], models: dict[str, str], out: Path, test: str | None, only: str | None,
                max_effects: int, jobs: int):
    """One case per antenna (key: its name); no run draws from its seed (a diagnosis is deterministic)."""
    from gmrt_sweep import Case, Sweep
    cases = []
    for name, rec in recs.items():
        spec = {'antenna': name, 'recording': str(rec.resolve()), 'model': models[name], 'out': str(out.resolve()),
                'test': test or '', 'only': only or '', 'max_effects': int(max_effects), 'jobs': int(jobs)}
        cases.append(Case(name, spec, group=name, cost=_size(rec)))
    return Sweep('doctor fleet', 'gmrt_doctor.fleet:run_antenna', cases, seed=0)


def _size(rec: Path) -> float:
    """Relative cost of a diagnosis: the bag's size (MB), a proxy for the recording's length."""
    try:
        return max(1.0, sum(f.stat().st_size for f in rec.iterdir() if f.is_file()) / 1e6)
    except OSError:
        return 1.0


def _refused(message: str) -> dict:
    return {'verdict': 'error', 'error': message.splitlines()[0] if message else 'error', 'small': False,
            'effects_json': '[]', 'explained_share': float('nan'), 'seconds': 0.0, 'simulations': 0,
            'test_kind': '', 'duration_s': float('nan')}


def run_antenna(spec: dict, seed) -> dict:
    """Diagnose one antenna's recording and write OUT/<antenna>/ (the sweep's run function)."""
    from gmrt_common.params import load_params
    from .bagio import read_recording
    from .cli import candidates
    from .diagnose import diagnose
    from .recording import RecordingError
    from .report import json_safe, write_outputs
    from .threads import single_threaded_blas
    single_threaded_blas()
    rec_path, model = spec['recording'], spec['model']
    try:
        p = load_params(model)
    except InputError as exc:           # changed since the command checked it
        return _refused(f'model config refused: {exc}')
    try:
        rec = read_recording(rec_path, kind=spec['test'] or None, motor_only=p.sim.load == 'motor_only')
        d = diagnose(rec, p, candidates=candidates(spec['only']), jobs=int(spec['jobs']),
                     max_effects=int(spec['max_effects']))
    except RecordingError as exc:
        msg = str(exc)
        return _refused(msg if msg.startswith(rec_path) else f'{rec_path}: {msg}')
    except Exception as exc:     # noqa: BLE001 - a recording no check foresaw: its antenna's row, the fleet goes on
        return _refused(f'{rec_path}: {type(exc).__name__}: {exc}')
    _write_whole(Path(spec['out']) / spec['antenna'], lambda tmp: write_outputs(d, tmp, model, rec_path))
    js = d.as_json()
    effects = [{'effect': e['effect'], 'form': e['form'], 'acts_at': e['acts_at'], 'params': e['params'],
                'uncertainty': e['uncertainty'], 'units': e['units']} for e in js['effects']]
    share = js.get('explained_share')
    return {'verdict': d.verdict, 'error': '', 'small': bool(d.remainder.get('small', False)),
            'effects_json': json.dumps(json_safe(effects), default=_plain, allow_nan=False),
            'explained_share': float('nan') if share is None else float(share), 'seconds': float(d.seconds),
            'simulations': int(d.n_sims), 'test_kind': str(rec.kind), 'duration_s': float(rec.duration)}


def _plain(o):
    return o.item() if hasattr(o, 'item') else str(o)


def _write_whole(target: Path, write) -> None:
    """write(folder) into a temporary folder beside `target`, then renamed to it (whole or absent)."""
    tmp = Path(tempfile.mkdtemp(dir=target.parent, prefix=f'.{target.name}.', suffix='.tmp'))
    try:
        os.chmod(tmp, 0o777 & ~_umask())
        write(tmp)
        if target.exists():
            if _is_bag(target) or not (target / 'diagnosis.json').exists():
                raise FleetError(f'{target}: there already, and not an earlier diagnosis of this fleet; '
                                 f'give another --out')
            shutil.rmtree(target)
        os.rename(tmp, target)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def _umask() -> int:
    m = os.umask(0)
    os.umask(m)
    return m


def clean(out: Path, sweep) -> None:
    """Before `sweep` runs in OUT: remove the temporary antenna folders a killed run left, and the refused
    antennas' rows (a rerun tries them again); a folder holding another sweep is left to the engine to refuse."""
    import pyarrow.compute as pc
    import pyarrow.parquet as pq
    from gmrt_sweep import read_results
    folder = out / SWEEP_DIR
    try:
        same = json.loads((folder / 'sweep.json').read_text()).get('fingerprint') == sweep.fingerprint()
    except (OSError, ValueError):
        same = False
    if not same:
        return
    for p in out.glob('.*.tmp'):
        if p.is_dir():
            shutil.rmtree(p, ignore_errors=True)
    t = read_results(folder)
    if 'error' not in t.column_names or not t.num_rows:
        return
    keep = t.filter(pc.equal(t.column('error'), ''))
    if keep.num_rows == t.num_rows:
        return
    tmp = folder / '.results.parquet.tmp'
    pq.write_table(keep, tmp)
    os.replace(tmp, folder / 'results.parquet')
    for p in folder.glob('part-*.parquet'):
        p.unlink()


def complete(out: Path, sweep) -> bool:
    """Whether OUT/.sweep/ holds a row of every antenna of `sweep` already."""
    from gmrt_sweep import read_results
    folder = out / SWEEP_DIR
    if not folder.is_dir():
        return False
    done = set(read_results(folder).column('_key').to_pylist())
    return all(c.key in done for c in sweep.cases)


def summary(table, recs: dict[str, Path], models: dict[str, str], out: Path, source: str, model: str) -> dict:
    """fleet.json: one entry per antenna, in name order."""
    ants = []
    for r in table.to_pylist():
        name = r['_key']
        ok = not r['error']
        share = r['explained_share']
        ants.append({'antenna': name, 'recording': str(recs[name]), 'model': models[name], 'verdict': r['verdict'],
                     'small': r['small'], 'effects': json.loads(r['effects_json']),
                     'explained_share': None if share is None or not math.isfinite(share) else share,
                     'seconds': r['seconds'] if ok else None, 'simulations': r['simulations'],
                     'test_kind': r['test_kind'] or None,
                     'duration_s': r['duration_s'] if ok else None,
                     'error': r['error'] or None, 'outputs': str(out / name) if ok else None})
    return {'recordings': str(source), 'model': str(model), 'antennas': ants,
            'diagnosed': sum(a['error'] is None for a in ants), 'refused': sum(a['error'] is not None for a in ants)}


def _effect_cell(e: dict) -> str:
    units = e.get('units') or {}
    vals = ', '.join(f'{k}={v:.4g}' + (f' {units[k]}' if units.get(k) else '')
                     for k, v in e['params'].items() if isinstance(v, (int, float)))
    return f"{e['effect']}/{e['form']}" + (f' ({vals})' if vals else '')


def cells(a: dict) -> list[str]:
    """A fleet.json entry as the table's cells: antenna, verdict, effects, explained share, seconds."""
    if a['error']:
        return [a['antenna'], 'error', a['error'], '', '']
    small = ' (small)' if a['small'] else ''
    share = '' if a['explained_share'] is None else f"{100 * a['explained_share']:.0f} %"
    return [a['antenna'], a['verdict'] + small, '; '.join(_effect_cell(e) for e in a['effects']) or '-', share,
            f"{a['seconds']:.1f}"]


HEADER = ['antenna', 'verdict', 'effects found (parameters)', 'explained', 'seconds']


def table(s: dict) -> str:
    """The fleet as aligned text."""
    rows = [HEADER] + [cells(a) for a in s['antennas']]
    w = [max(len(r[i]) for r in rows) for i in range(len(HEADER) - 1)]
    return '\n'.join('  '.join(c.ljust(w[i]) for i, c in enumerate(r[:-1])) + '  ' + r[-1] for r in rows)


def markdown(s: dict) -> str:
    """The fleet as a Markdown table (fleet.md)."""
    esc = (lambda c: c.replace('|', '\\|'))
    out = ['| ' + ' | '.join(HEADER) + ' |', '|---|---|---|---|---|']
    out += ['| ' + ' | '.join(esc(c) for c in cells(a)) + ' |' for a in s['antennas']]
    return '\n'.join(out) + '\n'
