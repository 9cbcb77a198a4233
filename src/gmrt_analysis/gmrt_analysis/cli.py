"""The ``gmrt`` command: a dispatcher table of subcommands, imported lazily.

Each entry maps a command (one or two words) to ``module:function``; the
function takes the remaining argv and returns an exit code.
"""
from __future__ import annotations

import importlib
import os
import sys

COMMANDS = {
    # command: (module:function, one-line help)
    'run': ('gmrt_analysis.main_job:main', 'the main job of `make run`: simulate, summarise, write the reports'),
    'report chapter2': ('gmrt_analysis.chapter2:main', "reproduce the seed's chapter 2 (figures + summary.json)"),
    'report chapter3': ('gmrt_lqg.report:main', "reproduce the seed's chapter 3 (optimal controllers)"),
    'calibrate current-loop': ('gmrt_analysis.calibrate:main', 'solve L_a and the loop-gain factor for the 333 Hz current loop'),
    'bench sim': ('gmrt_analysis.bench_sim:main', 'batch simulator speed and accuracy against a reference integration'),
    'bench graph': ('gmrt_bringup.bench:main', 'node-graph lockstep speed and real-time deadline misses'),
    'bench determinism': ('gmrt_bringup.determinism:main', 'N unpaced graph runs: every bag re-simulates and equals the first'),
    'design': ('gmrt_lqg.cli:main', 'design LQR / LQ tracker / estimator / LQG / LQI and print gains'),
    'compare-controllers': ('gmrt_lqg.compare:main', 'classical loop vs LQG vs LQG with integral action'),
    'up': ('gmrt_bringup.up:main', 'start a scenario as a graph of node processes (a launch file)'),
    'rates': ('gmrt_bringup.rates:main', "each topic's rate in sim time, as an outside subscriber sees it"),
    'replay': ('gmrt_bringup.replay:main', 're-simulate a bag and report per-signal differences'),
    'conform': ('gmrt_bringup.conform:main', "a controller's conformance battery: gmrt conform -- COMMAND..."),
    'compare': ('gmrt_bringup.compare:main', 'overlay two bags as plots and numbers'),
    'bag': ('gmrt_bringup.bag_cli:main', 'bag info BAG | bag recover BAG: look into a bag, rebuild a cut-off one'),
    'doctor': ('gmrt_doctor.cli:main', 'locate, explain and model a simulation/recording mismatch'),
    'doctor-bench': ('gmrt_doctor.bench:main', 'prove the doctor on recordings with concealed effects'),
    'study wind': ('gmrt_study.cli:main', 'pointing error in wind: classical vs LQG vs LQG + integral, over a fleet'),
    'bench sweep': ('gmrt_study.bench:main', 'sweep engine: runs per minute serial vs Dask LocalCluster, overhead'),
    'import daq': ('gmrt_sysid.cli_daq:import_main', 'DAQ text / CSV file -> a recording (bag) in the graph layout'),
    'export daq': ('gmrt_sysid.cli_daq:export_main', 'a recording (bag) -> DAQ text, readable by `gmrt import daq`'),
    'excite': ('gmrt_sysid.cli_excite:main', 'design a test signal (prbs | sweep | multisine) as a graph scenario'),
    'sysid frf': ('gmrt_sysid.cli_frf:main', 'frequency response (H1/H2, Welch, coherence, bands; the seed FFT program)'),
    'sysid era': ('gmrt_sysid.cli_modal:era_main', 'ERA state-space model, stabilisation diagram, modal table'),
    'sysid n4sid': ('gmrt_sysid.cli_modal:n4sid_main', 'N4SID state-space model and modal table'),
    'sysid greybox': ('gmrt_sysid.cli_greybox:main', "per-antenna physical parameters, fit %, resid; the antenna's params file"),
    'sysid c02': ('gmrt_sysid.c02:main', "parameter sets explaining the seed's measured figures (config/azimuth_c02.yaml)"),
    'reduce': ('gmrt_sysid.cli_reduce:main', 'Hankel singular values, balanced truncation, LQG on the reduced model'),
}


def _usage() -> str:
    width = max(len(k) for k in COMMANDS)
    lines = ['usage: gmrt COMMAND [ARGS...]   (gmrt COMMAND --help for its options)', '', 'commands:']
    lines += [f'  {k:<{width}}  {v[1]}' for k, v in COMMANDS.items()]
    return '\n'.join(lines)


def _groups() -> dict[str, list[str]]:
    """{first word: [two-word commands]} of the commands that come in groups (report, bench, ...)."""
    out: dict[str, list[str]] = {}
    for k in COMMANDS:
        if ' ' in k:
            out.setdefault(k.split()[0], []).append(k)
    return out


def _group_usage(group: str) -> str:
    keys = _groups()[group]
    width = max(len(k) for k in keys)
    return '\n'.join([f'usage: gmrt {group} {{{",".join(k.split()[1] for k in keys)}}} [ARGS...]   '
                      f'(gmrt {group} NAME --help for its options)', '', 'commands:']
                     + [f'  {k:<{width}}  {COMMANDS[k][1]}' for k in keys])


def _one_line_error(self, message):
    """argparse's error of a command as one line naming the command and --help (argparse prints the
    usage line and then the error: two lines for a word given to a number option), exit status 2."""
    self.exit(2, f'{self.prog}: {message} (see {self.prog} --help)\n')


def main(argv: list[str] | None = None) -> int:
    """Run one gmrt command (its argparse errors in one line while it runs)."""
    import argparse
    before = argparse.ArgumentParser.error
    argparse.ArgumentParser.error = _one_line_error
    try:
        return _main(argv)
    finally:
        argparse.ArgumentParser.error = before


def _main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] in ('-h', '--help', 'help'):
        print(_usage())
        return 0
    for n in (2, 1):
        key = ' '.join(argv[:n])
        if len(argv) >= n and key in COMMANDS:
            target, _ = COMMANDS[key]
            mod_name, func = target.split(':')
            try:
                mod = importlib.import_module(mod_name)
            except ModuleNotFoundError as exc:
                if exc.name and mod_name.startswith(exc.name):
                    print(f'gmrt {key}: not available in this build ({exc.name} is missing)', file=sys.stderr)
                    return 2
                raise
            from gmrt_common.errors import InputError
            try:
                return int(getattr(mod, func)(argv[n:]) or 0)
            except InputError as exc:         # bad input: one line, never a traceback
                print(f'gmrt {key}: {exc}', file=sys.stderr)
                return 2
            except KeyboardInterrupt:         # Ctrl-C: the command stops, one line
                print(f'gmrt {key}: interrupted', file=sys.stderr)
                return 130
            except BrokenPipeError:           # `gmrt ... | head`: the reader has what it wanted
                os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
                return 141
            except OSError as exc:            # a path to read or write that the machine refuses
                where = ' -> '.join(str(p) for p in (exc.filename, exc.filename2) if p) or 'a file'
                if isinstance(exc, (FileExistsError, NotADirectoryError)):
                    fix = 'a file is in the way of an output directory; give another --out'
                elif isinstance(exc, PermissionError):
                    fix = 'permission denied; check its permissions or give another path'
                else:
                    fix = f'{exc.strerror or exc} (check the path, its permissions and the free space)'
                print(f'gmrt {key}: {where}: {fix}', file=sys.stderr)
                return 2
    group = argv[0]
    if group in _groups():
        if len(argv) == 1 or argv[1] in ('-h', '--help'):
            print(_group_usage(group), file=sys.stdout if len(argv) > 1 else sys.stderr)
            return 0 if len(argv) > 1 else 2
        print(f'gmrt {group}: unknown command {argv[1]!r}\n\n{_group_usage(group)}', file=sys.stderr)
        return 2
    import difflib
    near = difflib.get_close_matches(argv[0], sorted({k.split()[0] for k in COMMANDS}), n=1)
    hint = f" (did you mean '{near[0]}'?)" if near else ''
    print(f'gmrt: unknown command {argv[0]!r}{hint}\n\n{_usage()}', file=sys.stderr)
    return 2


if __name__ == '__main__':
    sys.exit(main())
