"""Every bad input a user (or a hostile tester) can give the commands: one clear line, a failing exit status.

Each case runs a real command (`gmrt ...`, `ros2 run ...`) in a subprocess on
files made in a temporary directory, and requires: the documented exit status,
no traceback, exactly one line on stderr, and the line's key words (the file,
key, topic or time, and the fix). docs/bad_inputs.md is this table;
``python src/gmrt_bringup/test/test_bad_inputs.py`` prints it from the actual
messages, and :func:`test_the_docs_table_lists_every_case` keeps the two in step.
"""
from __future__ import annotations

import dataclasses
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from gmrt_common.startup import loading

ROOT = Path(__file__).resolve().parents[3]
CONFIG = ROOT / 'config'
AZ = CONFIG / 'azimuth.yaml'
SCEN = CONFIG / 'scenarios' / 'velocity_step.yaml'


def _n_keys() -> int:
    from gmrt_common.axis_params import AxisParams
    from gmrt_common.params import specs
    return len(specs(AxisParams))


#: how many keys a full parameter set has (the partial file's message names it)
N_KEYS = _n_keys()
DOC = ROOT / 'docs' / 'bad_inputs.md'
ROS2 = shutil.which('ros2') or str(ROOT / 'bin' / 'ros2')


@dataclasses.dataclass(frozen=True)
class Case:
    id: str
    what: str                 # the bad input, in words
    argv: tuple               # command; {name} are files of the workspace below
    rc: int                   # exit status
    expect: tuple             # fragments the one stderr line must hold
    stdout_ok: bool = False   # the command also prints results (replay with notes)


G = ('gmrt',)
R = ('ros2', 'run', 'gmrt_velocity_loop', 'drive', '--ros-args', '--params-file')

CASES = [
    # ---------------------------------------------------------------- parameter files (library and nodes alike)
    Case('params-binary', 'a binary file as parameter file', G + ('design', 'lqr', '--config', '{binary}'), 2,
         ('{binary}', 'not a text file', 'YAML text')),
    Case('params-empty', 'an empty parameter file', G + ('design', 'lqr', '--config', '{empty}'), 2,
         ('{empty}', 'is empty', 'config/azimuth.yaml')),
    Case('params-comments', 'a parameter file of comments only', G + ('design', 'lqr', '--config', '{comments}'), 2,
         ('{comments}', 'is empty')),
    Case('params-dir', 'a directory where the parameter file goes', G + ('design', 'lqr', '--config', '{dir}'), 2,
         ('{dir}', 'is a directory', 'the .yaml file itself')),
    Case('params-missing', 'a parameter file that does not exist', G + ('design', 'lqr', '--config', '{missing}'), 2,
         ('{missing}', 'no such parameter file', 'check the path')),
    Case('params-huge', 'a 17 MB file as parameter file', G + ('design', 'lqr', '--config', '{huge}'), 2,
         ('{huge}', 'too large')),
    Case('params-yaml', 'a parameter file that is not YAML', G + ('design', 'lqr', '--config', '{notyaml}'), 2,
         ('{notyaml}', 'not valid YAML', 'line')),
    Case('params-misspelled', 'a misspelled key (R_mm)', G + ('design', 'lqr', '--config', '{misspelled}'), 2,
         ('{misspelled}', "unknown key 'motor.R_mm'", "did you mean 'motor.R_m'?")),
    Case('params-extra', 'an unknown extra key', G + ('design', 'lqr', '--config', '{extra}'), 2,
         ('{extra}', "unknown key 'motor.bogus'", 'remove it')),
    Case('params-partial', 'a parameter file with one key', G + ('design', 'lqr', '--config', '{partial}'), 2,
         ('{partial}', f'of the {N_KEYS} keys are missing', 'copy config/azimuth.yaml')),
    Case('params-type', "a wrong type (R_m: 'abc')", G + ('design', 'lqr', '--config', '{wrongtype}'), 2,
         ('{wrongtype}', "key 'motor.R_m'", 'expected a number')),
    Case('params-huge-value', 'a huge value (R_m: 1e400 = inf)', G + ('design', 'lqr', '--config', '{infvalue}'), 2,
         ('{infvalue}', "key 'motor.R_m'", 'not finite')),
    Case('params-range', 'a value out of range (R_m: -1.828)', G + ('design', 'lqr', '--config', '{negative}'), 2,
         ('{negative}', "key 'motor.R_m'", 'below the allowed range')),
    Case('params-is-scenario', 'a scenario given as parameter file', G + ('design', 'lqr', '--config', '{scenario}'), 2,
         ('{scenario}', 'a scenario, not a parameter file', "'params:'")),
    Case('doctor-binary-model', 'gmrt doctor with a binary model', G + ('doctor', '{bag}', '--model', '{binary}',
                                                                    '--out', '{out}'), 2,
         ('{binary}', 'not a text file')),
    Case('calibrate-binary', 'gmrt calibrate with a binary config', G + ('calibrate', 'current-loop', '--config',
                                                                        '{binary}'), 2,
         ('{binary}', 'not a text file')),
    Case('out-is-file', 'an output directory that is a file', G + ('report', 'chapter3', '--out', '{binary}'), 2,
         ('{binary}', 'a file is in the way', 'give another --out')),
    # ------------------------------------------------------------------------- nodes started with ros2 run
    Case('node-binary', 'ros2 run with a binary params file', R + ('{binary}',), 2,
         ('[drive]', '{binary}', 'not a text file')),
    Case('node-missing', 'ros2 run with a params file that does not exist', R + ('{missing}',), 2,
         ('[drive]', '{missing}', 'no such parameter file')),
    Case('node-dir', 'ros2 run with a directory as params file', R + ('{dir}',), 2,
         ('[drive]', '{dir}', 'is a directory')),
    Case('node-empty', 'ros2 run with an empty params file', R + ('{empty}',), 2,
         ('[drive]', '{empty}', 'is empty')),
    Case('node-misspelled', 'ros2 run with a misspelled key', R + ('{misspelled}',), 2,
         ('[drive]', '{misspelled}', "unknown key 'motor.R_mm'", "did you mean 'motor.R_m'?")),
    Case('node-extra', 'ros2 run with an unknown extra key', R + ('{extra}',), 2,
         ('[drive]', '{extra}', "unknown key 'motor.bogus'")),
    Case('node-no-file', 'ros2 run without a params file', ('ros2', 'run', 'gmrt_velocity_loop', 'drive'), 2,
         ('[drive]', 'no axis parameters', '--params-file config/azimuth.yaml')),
    Case('node-unknown-param', 'ros2 run with -p controler:=lqg (misspelled node parameter)',
         R + (str(AZ), '-p', 'controler:=lqg'), 2,
         ('[drive]', "unknown parameter 'controler'", "did you mean 'controller'?")),
    Case('node-param-type', 'ros2 run with -p safe_stop_rate:=abc', R + (str(AZ), '-p', 'safe_stop_rate:=abc'), 2,
         ('[drive]', "parameter 'safe_stop_rate'", 'expected a number')),
    Case('node-param-yaml', "ros2 run with -p 'safe_stop_rate:=[1'", R + (str(AZ), '-p', 'safe_stop_rate:=[1'), 2,
         ('[drive]', 'not valid YAML', 'quote it')),
    Case('node-unknown-exe', 'ros2 run of an executable the package lacks', ('ros2', 'run', 'gmrt_plant', 'nope'), 1,
         ("No executable found: 'nope'", 'plant, wind')),
    # --------------------------------------------------------------------------------------- scenarios
    Case('scenario-binary', 'gmrt up with a binary scenario', G + ('up', '{binary}'), 2,
         ('{binary}', 'not a text file', 'scenario is YAML text')),
    Case('scenario-empty', 'gmrt up with an empty scenario', G + ('up', '{empty}'), 2, ('{empty}', 'is empty')),
    Case('scenario-dir', 'gmrt up with a directory', G + ('up', '{dir}'), 2, ('{dir}', 'is a directory')),
    Case('scenario-missing', 'gmrt up with a scenario that does not exist', G + ('up', '{missing}'), 2,
         ('{missing}', 'no such scenario')),
    Case('scenario-misspelled', "a misspelled scenario key ('duraton')", G + ('up', '{scen_misspelled}'), 2,
         ('{scen_misspelled}', "unknown key 'duraton'", "did you mean 'duration'?")),
    Case('scenario-graph-key', "a misspelled graph key ('exchange_rat')", G + ('up', '{scen_graphkey}'), 2,
         ("unknown key 'graph.exchange_rat'", "did you mean 'graph.exchange_rate'?")),
    Case('scenario-is-params', 'a parameter file given as scenario', G + ('up', str(AZ)), 2,
         ('a parameter file', 'not a scenario')),
    Case('scenario-type', "a wrong type (duration: ten)", G + ('up', '{scen_type}'), 2,
         ("key 'duration' must be a finite number", "'ten'")),
    Case('scenario-huge', 'a huge duration (1e300 s)', G + ('up', '{scen_huge}'), 2,
         ("'duration' must be in (0, 1e+06] s",)),
    Case('scenario-rate', "graph.exchange_rate: abc", G + ('up', '{scen_rate}'), 2,
         ('graph.exchange_rate must be a number',)),
    Case('scenario-command', "a misspelled command kind ('ramps')", G + ('up', '{scen_kind}'), 2,
         ("'reference'", "did you mean 'ramp'?")),
    Case('scenario-travel', 'a start outside the axis travel (theta0 = 5 rad)', G + ('up', '{scen_travel}'), 2,
         ('outside the axis travel', 'limits.travel_max', 'start inside it')),
    # it deadlocked at t = 0 (the plant's first tacho reading outside the drive's range) until the watchdog
    Case('scenario-overspeed', 'tracking from the start a ramp the motor cannot turn (0.05 rad/s)',
         G + ('up', '{scen_fast}'), 2, ("'reference' ramps at 0.05 rad/s", 'above limits.speed_max',
                                        'lower the rate or start at rest')),
    Case('scenario-exchange-ns', 'graph.exchange_rate 300 Hz (a period of no whole ns)', G + ('up', '{scen_ex300}'),
         2, ('graph.exchange_rate 300 Hz', 'not a whole number of ns', 'divides 1e9')),
    Case('scenario-duplicate-key', 'a key given twice in a scenario (the last one was taken silently)',
         G + ('up', '{scen_dupkey}'), 2, ('{scen_dupkey}', "key 'duration' is given twice", 'keep one')),
    Case('up-duration-before-switch', 'gmrt up --duration shorter than a scheduled switch (was not checked)',
         G + ('up', '{scen_switch}', '--duration', '10'), 2,
         ('--duration 10 s ends the run before', 'lqg at 20 s', 'give a longer --duration')),
    Case('up-duration', 'gmrt up --duration 1e-7 (off the 5 ms grid)', G + ('up', str(SCEN), '--duration', '1e-7'), 2,
         ('not a whole number of exchange periods', 'use 0.005 s')),
    Case('up-duration-nan', 'gmrt up --duration nan', G + ('up', str(SCEN), '--duration', 'nan'), 2,
         ('--duration must be in (0, 1e+06]',)),
    Case('up-controller', 'gmrt up --controller pid', G + ('up', str(SCEN), '--controller', 'pid'), 2,
         ('--controller must be one of position_loop, lqg, none',)),
    Case('up-bag-exists', 'gmrt up --record onto an existing bag', G + ('up', str(SCEN), '--record', '{bag}'), 2,
         ('{bag}', 'exists already')),
    Case('up-partial-exists', 'gmrt up --record where an interrupted recording lies (BAG.partial)',
         G + ('up', str(SCEN), '--record', '{partial_name}'), 2,
         ('{partial_name}.partial exists (an interrupted recording)', 'gmrt bag recover')),
    Case('up-record-in-file', 'gmrt up --record under a file', G + ('up', str(SCEN), '--record', '{binary}/bag'), 2,
         ('{binary} is not a directory',)),
    # these ran: with no recording, in real time ignoring --fast, with the node logs nowhere
    Case('up-record-empty', "gmrt up --record ''", G + ('up', str(SCEN), '--record', ''), 2,
         ('--record needs a path',)),
    Case('up-fast-realtime', 'gmrt up --fast --realtime', G + ('up', str(SCEN), '--fast', '--realtime'), 2,
         ('--realtime runs on the wall clock: give one of them',)),
    Case('up-run-dir-file', 'gmrt up --run-dir onto a file', G + ('up', str(SCEN), '--run-dir', '{binary}'), 2,
         ('--run-dir {binary} is a file',)),
    # -------------------------------------------------------------------------------------------- bags
    Case('replay-missing', 'gmrt replay of a bag that does not exist', G + ('replay', '{missing}'), 2,
         ('{missing}', 'no such bag')),
    Case('replay-file', 'gmrt replay of a file that is not a bag', G + ('replay', '{binary}'), 2,
         ('{binary}', 'not a bag')),
    Case('replay-empty', "gmrt replay ''", G + ('replay', ''), 2, ('no bag given (an empty path)',)),
    Case('replay-bad-metadata', "gmrt replay of a bag whose metadata.yaml is not rosbag2's",
         G + ('replay', '{badmeta}'), 2, ("its metadata.yaml is not a rosbag2 one", 'gmrt bag recover')),
    Case('replay-dir', 'gmrt replay of a directory that is not a bag', G + ('replay', '{dir}'), 2,
         ('{dir}', 'no metadata.yaml')),
    Case('replay-truncated', 'gmrt replay of a bag whose .mcap was cut off', G + ('replay', '{trunc}'), 2,
         ('{trunc}', 'damaged', 'gmrt bag recover {trunc}')),
    Case('compare-truncated', 'gmrt compare with a cut-off bag', G + ('compare', '{trunc}', '{bag}', '--out', '{out}'),
         2, ('{trunc}', 'damaged', 'gmrt bag recover {trunc}')),
    Case('replay-partial', 'gmrt replay of a recording still running or killed (BAG.partial)',
         G + ('replay', '{partial_name}'), 2, ('{partial_name}.partial', 'gmrt bag recover')),
    Case('replay-lacking', 'gmrt replay of a bag lacking the reference, demand and applied demand',
         G + ('replay', '{lacking}'), 2,
         ('{lacking}', 'lacks command/reference', 'drive/applied_demand', 'gmrt up --record')),
    Case('replay-not-gmrt', 'gmrt replay of a bag without the scenario custom data', G + ('replay', '{foreign}'), 2,
         ('{foreign}', 'not recorded by `gmrt up --record`')),
    Case('replay-against-binary', 'gmrt replay --against a binary file', G + ('replay', '{bag}', '--against',
                                                                              '{binary}'), 2,
         ('{binary}', 'not a text file')),
    Case('compare-out-file', 'gmrt compare --out onto a file', G + ('compare', '{bag}', '{bag}', '--out', '{binary}'), 2,
         ('{binary}', 'is a file')),
    Case('recover-nothing', 'gmrt bag recover of a file cut inside its first chunk', G + ('bag', 'recover',
                                                                                        '{trunc_early}'), 2,
         ('no complete message to recover',)),
    # ----------------------------------------------------------------------------------- gmrt conform
    Case('conform-late-max', 'gmrt conform --late-max -1', G + ('conform', '--late-max', '-1', '--', 'python3', 'c.py'),
         2, ("--late-max must be a fraction of the demands from 0 to 1", "got '-1'", 'e.g. --late-max 0.05')),
    Case('conform-late-max-nan', 'gmrt conform --late-max nan', G + ('conform', '--late-max', 'nan', '--', 'python3',
                                                                     'c.py'), 2,
         ("--late-max must be a fraction", "got 'nan'")),
    Case('conform-startup-timeout', 'gmrt conform --startup-timeout 0', G + ('conform', '--startup-timeout', '0', '--',
                                                                            'python3', 'c.py'), 2,
         ('--startup-timeout must be a number of seconds in (0, 86400]', "got '0'", 'e.g. --startup-timeout 30')),
    Case('conform-startup-timeout-text', 'gmrt conform --startup-timeout soon',
         G + ('conform', '--startup-timeout', 'soon', '--', 'python3', 'c.py'), 2,
         ('--startup-timeout must be a number of seconds', "got 'soon'")),
    Case('conform-keep-file', 'gmrt conform --keep onto a file', G + ('conform', '--keep', '{binary}', '--', 'python3',
                                                                     'c.py'), 2,
         ('--keep {binary} is a file', 'give a directory')),
    Case('conform-keep-not-empty', 'gmrt conform --keep onto a directory with files in it',
         G + ('conform', '--keep', '{workspace}', '--', 'python3', 'c.py'), 2,
         ('--keep {workspace} is not empty', 'a new or an empty directory')),
    Case('conform-command', 'gmrt conform -- a command that is not on PATH', G + ('conform', '--', 'mycontroler'), 2,
         ("the controller command 'mycontroler' is not on PATH", '-- python3 examples/outside_controller/')),
    Case('conform-rows-empty', "gmrt conform --rows '' (an empty list: it ran every row)",
         G + ('conform', '--rows', '', '--', 'python3', 'c.py'), 2,
         ("--rows '' names no row; give one or more of: step,", '(or leave --rows out for all)')),
    # ------------------------------------------------------------------ numeric options (gmrt_common.cli_numbers)
    Case('excite-amplitude-nan', 'gmrt excite prbs --amplitude nan',
         G + ('excite', 'prbs', '--amplitude', 'nan', '--band', '0.1', '1', '--out', '{out}.yaml'), 2,
         ('gmrt excite: --amplitude must be a number > 0 V', 'got nan')),
    Case('excite-amplitude-zero', 'gmrt excite sweep --amplitude 0',
         G + ('excite', 'sweep', '--amplitude', '0', '--out', '{out}.yaml'), 2, ('--amplitude must be', 'got 0')),
    Case('excite-band-reversed', 'gmrt excite sweep --band 1 0.5 (reversed)',
         G + ('excite', 'sweep', '--amplitude', '0.3', '--band', '1', '0.5', '--out', '{out}.yaml'), 2,
         ('--band HI must be a number in (1, 250] Hz', 'above LO', 'got 0.5')),
    Case('excite-band-inf', 'gmrt excite prbs --band 0.1 inf',
         G + ('excite', 'prbs', '--amplitude', '0.3', '--band', '0.1', 'inf', '--out', '{out}.yaml'), 2,
         ('--band HI must be', 'got inf')),
    Case('excite-offset-nan', 'gmrt excite prbs --offset nan',
         G + ('excite', 'prbs', '--amplitude', '0.3', '--offset', 'nan', '--out', '{out}.yaml'), 2,
         ('--offset must be a finite number of V', 'got nan')),
    Case('excite-periods-negative', 'gmrt excite multisine --periods -2',
         G + ('excite', 'multisine', '--amplitude', '0.3', '--periods', '-2', '--out', '{out}.yaml'), 2,
         ('--periods must be an integer >= 1', 'got -2')),
    Case('excite-period-zero', 'gmrt excite multisine --period 0',
         G + ('excite', 'multisine', '--amplitude', '0.3', '--period', '0', '--out', '{out}.yaml'), 2,
         ('--period must be a number in (0, 3600] s', 'got 0')),
    Case('excite-length-huge', 'gmrt excite sweep --length 1e12 (14 PiB of samples)',
         G + ('excite', 'sweep', '--amplitude', '0.3', '--length', '1e12', '--out', '{out}.yaml'), 2,
         ('--length must be a number in (0, 3600] s', 'got 1e+12')),
    Case('excite-too-long', 'gmrt excite multisine --periods 1000 (a design of 5.6 h)',
         G + ('excite', 'multisine', '--amplitude', '0.3', '--periods', '1000', '--out', '{out}.yaml'), 2,
         ('the design lasts 20007 s, more than the 3600 s', 'fewer --periods')),
    Case('bench-sim-negative', 'gmrt bench sim --duration -5', G + ('bench', 'sim', '--duration=-5'), 2,
         ('gmrt bench sim: --duration must be a number in (0, 3600] s of sim time', 'got -5')),
    Case('bench-sim-nan', 'gmrt bench sim --duration nan', G + ('bench', 'sim', '--duration', 'nan'), 2,
         ('--duration must be a number in (0, 3600]', 'got nan')),
    Case('bench-sim-huge', 'gmrt bench sim --duration 1e12 (14 PiB of samples)',
         G + ('bench', 'sim', '--duration', '1e12'), 2, ('--duration must be a number in (0, 3600]', 'got 1e+12')),
    Case('compare-controllers-step-nan', 'gmrt compare-controllers --step-deg nan',
         G + ('compare-controllers', '--config', str(AZ), '--step-deg', 'nan'), 2,
         ('--step-deg must be a number in (0, 270] deg', 'limits.travel_max', 'got nan')),
    Case('compare-controllers-step-zero', 'gmrt compare-controllers --step-deg 0',
         G + ('compare-controllers', '--config', str(AZ), '--step-deg', '0'), 2, ('--step-deg must be', 'got 0')),
    Case('compare-controllers-step-travel', 'gmrt compare-controllers --step-deg 1000 (beyond the travel)',
         G + ('compare-controllers', '--config', str(AZ), '--step-deg', '1000'), 2,
         ('--step-deg must be a number in (0, 270] deg', 'got 1000')),
    Case('compare-controllers-tau-inf', 'gmrt compare-controllers --tau-w inf',
         G + ('compare-controllers', '--config', str(AZ), '--tau-w', 'inf'), 2,
         ('--tau-w must be a finite number of N m', 'got inf')),
    Case('frf-input-hold-nan', 'gmrt sysid frf --input-hold nan (wrote NaN-filled outputs, exit 0)',
         G + ('sysid', 'frf', '{bag}', '--model', str(AZ), '--out', '{out}', '--input-hold', 'nan'), 2,
         ("gmrt sysid frf: --input-hold must be a number in [0, 0.1] s", 'got nan')),
    Case('frf-start-negative', 'gmrt sysid frf --start -5', G + ('sysid', 'frf', '{bag}', '--model', str(AZ), '--out', '{out}', '--start=-5'), 2,
         ('--start must be a number >= 0 s', 'got -5')),
    Case('frf-start-after-end', 'gmrt sysid frf --start 100 (after the recording ends)',
         G + ('sysid', 'frf', '{bag}', '--model', str(AZ), '--out', '{out}', '--start', '100'), 2, ('--start 100 s is after the recording ends',)),
    Case('frf-segment-long', 'gmrt sysid frf --segment 1e9 (was cut to the record silently)',
         G + ('sysid', 'frf', '{bag}', '--model', str(AZ), '--out', '{out}', '--method', 'welch', '--segment', '1e9'), 2,
         ('--segment 1e+09 s is longer than the', 's analysed')),
    Case('frf-band-reversed', 'gmrt sysid frf --band 5 1 (a traceback: zero-size array)',
         G + ('sysid', 'frf', '{bag}', '--model', str(AZ), '--out', '{out}', '--band', '5', '1'), 2, ('--band HI must be a number in (5, 1e+06] Hz', 'got 1')),
    Case('frf-band-empty', 'gmrt sysid frf --band 1000 2000 (no line of the estimate in it)',
         G + ('sysid', 'frf', '{bag}', '--model', str(AZ), '--out', '{out}', '--band', '1000', '2000'), 2, ('lies in --band 1000 2000 Hz',)),
    Case('determinism-scenario-binary', 'gmrt bench determinism with a binary scenario (was exit 1, "no bag")',
         G + ('bench', 'determinism', '--runs', '1', '--scenario', '{binary}'), 2,
         ('gmrt bench determinism: {binary}: not a text file', 'a scenario is YAML text')),
    Case('determinism-scenario-params', 'gmrt bench determinism with a parameter file as scenario',
         G + ('bench', 'determinism', '--runs', '1', '--scenario', str(AZ)), 2,
         ("a parameter file ('ros__parameters:'), not a scenario",)),
    Case('determinism-load-negative', 'gmrt bench determinism --load -1 (was accepted)',
         G + ('bench', 'determinism', '--load=-1'), 2, ('--load must be an integer in [0, 64]', 'got -1')),
    Case('determinism-runs-zero', 'gmrt bench determinism --runs 0', G + ('bench', 'determinism', '--runs', '0'), 2,
         ('--runs must be an integer in [1, 1000]', 'got 0')),
    Case('int-option-word', 'a word for an integer option (argparse printed its usage line, then the error)',
         G + ('doctor-bench', '--cases', 'abc'), 2,
         ("gmrt doctor-bench: argument --cases: invalid int value: 'abc'", 'see gmrt doctor-bench --help')),
    Case('missing-argument', 'a command without its required arguments',
         G + ('doctor',), 2, ('gmrt doctor: the following arguments are required', 'see gmrt doctor --help')),
    Case('determinism-duration-nan', 'gmrt bench determinism --duration nan',
         G + ('bench', 'determinism', '--duration', 'nan'), 2,
         ('--duration must be a number in (0, 1e+06] s of sim time', 'got nan')),
    Case('determinism-duration-grid', 'gmrt bench determinism --duration 0.0001 (off the 5 ms grid)',
         G + ('bench', 'determinism', '--duration', '0.0001'), 2,
         ('--duration: duration 0.0001 s is not a whole number of exchange periods', 'use 0.005 s')),
    Case('bench-graph-nan', 'gmrt bench graph --lockstep-duration nan (a traceback after a graph had started)',
         G + ('bench', 'graph', '--lockstep-duration', 'nan'), 2,
         ('gmrt bench graph: --lockstep-duration must be a number in (0, 1e+06] s of sim time', 'got nan')),
    Case('bench-graph-rates', 'gmrt bench graph --rates 200,abc', G + ('bench', 'graph', '--rates', '200,abc'), 2,
         ("--rates: 'abc' is not a number",)),
    Case('bench-sweep-inf', 'gmrt bench sweep --duration inf (a traceback)', G + ('bench', 'sweep', '--duration', 'inf'),
         2, ('gmrt bench sweep: --duration must be a number in (30, 86400] s', 'got inf')),
    Case('bench-sweep-workers', 'gmrt bench sweep --workers -3 (checked only after the serial sweep had run)',
         G + ('bench', 'sweep', '--workers=-3'), 2, ('--workers must be an integer in [1, 256]', 'got -3')),
    Case('rates-wait-nan', 'gmrt rates --wait nan', G + ('rates', '--wait', 'nan'), 2,
         ('gmrt rates: --wait must be a number in [0, 86400] s', 'got nan')),
    Case('study-duration-huge', 'gmrt study wind --duration 1e12', G + ('study', 'wind', '--out', '{out}', '--duration',
                                                                      '1e12'), 2,
         ('--duration must be at most 86400 s', 'got 1e+12')),
    Case('import-daq-tick', 'gmrt import daq --tick nan (was accepted)',
         G + ('import', 'daq', '{binary}', '--map', 'time=1,test_input=2', '--out', '{out}', '--tick', 'nan'), 2,
         ('gmrt import daq: --tick must be a number in (0, 10] s', 'got nan')),
    Case('reduce-rate-nan', 'gmrt reduce --rate nan', G + ('reduce', '--config', str(AZ), '--rate', 'nan'), 2,
         ('gmrt reduce: --rate must be a number in (0, 100000] Hz', 'got nan')),
    Case('era-fs-nan', 'gmrt sysid era --fs nan', G + ('sysid', 'era', '{bag}', '--fs', 'nan'), 2,
         ('gmrt sysid era: --fs must be a number in (0, 100000] Hz', 'got nan')),
    Case('n4sid-block-rows', 'gmrt sysid n4sid --block-rows -1 (negative dimensions)',
         G + ('sysid', 'n4sid', '{bag}', '--block-rows=-1'), 2, ('--block-rows must be an integer >= 2', 'got -1')),
    Case('greybox-iterations', 'gmrt sysid greybox --iterations -1',
         G + ('sysid', 'greybox', '{bag}', '--model', str(AZ), '--iterations=-1'), 2,
         ('--iterations must be an integer in [1, 10000]', 'got -1')),
    # ---------------------------------------------------------------------------------------- commands
    Case('unknown-command', 'a misspelled command (gmrt reprot)', G + ('reprot', 'chapter2'), 2,
         ("unknown command 'reprot'", "did you mean 'report'?")),
    Case('unknown-subcommand', 'gmrt report chapter4', G + ('report', 'chapter4'), 2,
         ("gmrt report: unknown command 'chapter4'",)),
]

#: bad inputs whose answer is more than one line on purpose (results with a note, or a usage text)
MULTI = {'unknown-command', 'unknown-subcommand'}


# ------------------------------------------------------------------------------------------------- files
def _workspace(d: Path) -> dict[str, str]:
    """The files the cases name, made in `d`."""
    az = AZ.read_text()
    files = {}

    def put(name: str, text: str | bytes) -> None:
        p = d / name
        p.write_bytes(text if isinstance(text, bytes) else text.encode())
        files[Path(name).stem if '.' in name else name] = str(p)

    put('binary.yaml', bytes(range(256)) * 8)
    put('empty.yaml', '')
    put('comments.yaml', '# nothing here\n\n# at all\n')
    put('notyaml.yaml', '/**:\n  ros__parameters: [\n')
    put('misspelled.yaml', az.replace('      R_m: 1.828', '      R_mm: 1.828', 1))
    put('extra.yaml', az.replace('      R_m: 1.828', '      R_m: 1.828\n      bogus: 1.0', 1))
    put('partial.yaml', '/**:\n  ros__parameters:\n    motor:\n      R_m: 1.0\n')
    put('wrongtype.yaml', az.replace('      R_m: 1.828', "      R_m: 'abc'", 1))
    put('infvalue.yaml', az.replace('      R_m: 1.828', '      R_m: 1e400', 1))
    put('negative.yaml', az.replace('      R_m: 1.828', '      R_m: -1.828', 1))
    (d / 'adir.yaml').mkdir()
    files['dir'] = str(d / 'adir.yaml')
    files['missing'] = str(d / 'nothere.yaml')
    huge = d / 'huge.yaml'
    with open(huge, 'wb') as fh:
        fh.truncate(17 * 1024 * 1024)       # sparse: its size is what is checked
    files['huge'] = str(huge)
    scen = SCEN.read_text().replace('params: ../azimuth.yaml', f'params: {AZ}')
    put('scenario.yaml', scen)
    put('scen_misspelled.yaml', scen.replace('duration: 10.0', 'duraton: 10.0'))
    put('scen_graphkey.yaml', scen.replace('exchange_rate: 200.0', 'exchange_rat: 200.0'))
    put('scen_type.yaml', scen.replace('duration: 10.0', 'duration: ten'))
    put('scen_huge.yaml', scen.replace('duration: 10.0', 'duration: 1e300'))
    put('scen_rate.yaml', scen.replace('exchange_rate: 200.0', 'exchange_rate: abc'))
    put('scen_kind.yaml', scen.replace('reference: {kind: hold, position: 0.0}', 'reference: {kind: ramps}'))
    put('scen_travel.yaml', scen.replace('initial: rest', 'initial: rest\ntheta0: 5.0'))
    put('scen_fast.yaml', scen.replace('initial: rest', 'initial: tracking').replace(
        'reference: {kind: hold, position: 0.0}', 'reference: {kind: ramp, rate: 0.05, start: 0.1}'))
    put('scen_ex300.yaml', scen.replace('exchange_rate: 200.0', 'exchange_rate: 300.0'))
    put('scen_dupkey.yaml', scen.replace('duration: 10.0', 'duration: 10.0\nduration: 20.0'))
    step = (CONFIG / 'scenarios' / 'position_step.yaml').read_text().replace('params: ../azimuth.yaml', f'params: {AZ}')
    put('scen_switch.yaml', step.replace('controller: position_loop', 'controller: position_loop\n'
                                          'switches: [{t: 20.0, controller: lqg}]'))
    files['out'] = str(d / 'out')
    files.update(_bags(d))
    files['scenario'] = str(d / 'scenario.yaml')
    files['workspace'] = str(d)
    return files


def _bags(d: Path) -> dict[str, str]:
    """A short velocity-step bag as `gmrt up --record` writes it (from the in-process runner, which is
    bit-identical to the graph), and damaged, partial, lacking and foreign copies of it."""
    from gmrt_bringup.bag import BagWriter, write_graph_bag
    from gmrt_sim.graph_runner import GraphRunner
    from gmrt_sim.graph_scenario import load_scenario
    sc = load_scenario(SCEN).with_(duration=1.0)
    res = GraphRunner(sc).run()
    out = {'bag': str(write_graph_bag(d / 'bag', res, sc))}
    mcap = d / 'bag' / 'bag.mcap'
    for name, cut in (('trunc', mcap.stat().st_size - 1000), ('trunc_early', 5000)):
        t = d / name
        t.mkdir()
        shutil.copy(d / 'bag' / 'metadata.yaml', t / 'metadata.yaml')
        (t / 'metadata.yaml').write_text((t / 'metadata.yaml').read_text().replace('bag.mcap', f'{name}.mcap'))
        (t / f'{name}.mcap').write_bytes(mcap.read_bytes()[:cut])
        out[name] = str(t / f'{name}.mcap') if name == 'trunc_early' else str(t)
    lacking = {k: v for k, v in res.items() if k not in ('command/reference', 'drive/applied_demand',
                                                          'position_loop/demand')}
    out['lacking'] = str(write_graph_bag(d / 'lacking', lacking, sc))
    w = BagWriter(d / 'foreign', 'mcap', {})
    w.close()
    out['foreign'] = str(d / 'foreign')
    (d / 'killed.partial').mkdir()
    out['partial_name'] = str(d / 'killed')
    shutil.copytree(d / 'bag', d / 'badmeta')
    (d / 'badmeta' / 'metadata.yaml').write_text('foo: 1\n')      # YAML, but not rosbag2's
    out['badmeta'] = str(d / 'badmeta')
    return out


@pytest.fixture(scope='module')
def files(tmp_path_factory):
    return _workspace(tmp_path_factory.mktemp('bad'))


def _argv(case: Case, files: dict) -> list[str]:
    return [a.format(**files) for a in case.argv]


def run_gmrt(argv: list[str]) -> tuple[int, str, str]:
    """`gmrt ARGS` in this process (the same dispatcher bin/gmrt runs; the imports are paid once)."""
    import contextlib
    import io
    from gmrt_analysis.cli import main
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = main(argv)
        except SystemExit as exc:          # argparse
            rc = exc.code if isinstance(exc.code, int) else 1
    return rc, out.getvalue(), err.getvalue()


def start_case(case: Case, files: dict) -> subprocess.Popen:
    argv = _argv(case, files)
    return subprocess.Popen([ROS2] + argv[1:], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)


def run_cases(cases, files: dict) -> dict[str, tuple[int, str, str]]:
    """Every case's (exit status, stdout, stderr): `ros2 run` ones as processes, all at once; `gmrt` in process."""
    procs = {c.id: start_case(c, files) for c in cases if c.argv[0] == 'ros2'}
    out = {c.id: run_gmrt(_argv(c, files)[1:]) for c in cases if c.argv[0] == 'gmrt'}
    for cid, p in procs.items():
        so, se = p.communicate(timeout=600)
        out[cid] = (p.returncode, so, se)
    return out


@pytest.fixture(scope='module')
def results(files):
    return run_cases(CASES, files)


@pytest.mark.parametrize('case', CASES, ids=[c.id for c in CASES])
def test_bad_input_gets_one_clear_line(case, files, results):
    rc, out, err = results[case.id]
    assert 'Traceback' not in out + err, err
    assert rc == case.rc, (rc, err)
    lines = [ln for ln in err.splitlines() if ln.strip() and not ln.startswith('[ERROR]')]
    if case.id not in MULTI:
        assert len(lines) == 1, err
    for frag in case.expect:
        assert frag.format(**files) in err, (frag, err)


def test_the_gmrt_command_itself_says_it_in_one_line(files):
    """The same through bin/gmrt as a process: one line, exit 2, no traceback."""
    p = subprocess.run([str(ROOT / 'bin' / 'gmrt'), 'design', 'lqr', '--config', files['binary']],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 2 and p.stderr.count('\n') == 1 and 'not a text file' in p.stderr, p.stderr


def test_refused_numbers_write_nothing(files, results):
    """The excite cases name {out}.yaml as the scenario to write: refused, it is not there (nor its .tmp)."""
    assert any(c.id.startswith('excite-') for c in CASES)
    out = Path(files['out'] + '.yaml')
    assert not out.exists() and not out.with_name(f'.{out.name}.tmp').exists()
    assert any(c.id.startswith('frf-') for c in CASES)
    assert not Path(files['out'], 'frf.json').exists()          # the refused frf cases write nothing there


def test_permission_denied_is_named(tmp_path):
    if os.geteuid() == 0:
        pytest.skip('root reads every file: no permission error to provoke')
    f = tmp_path / 'locked.yaml'
    f.write_text(AZ.read_text())
    f.chmod(0)
    p = subprocess.run([sys.executable, '-m', 'gmrt_analysis.cli', 'design', 'lqr', '--config', str(f)],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2 and 'permission denied' in p.stderr and 'Traceback' not in p.stderr


def test_replay_of_the_mcap_file_is_the_replay_of_its_bag(files):
    """`gmrt replay BAG/BAG.mcap` (the file, not the folder) replays the bag."""
    p = subprocess.run([sys.executable, '-m', 'gmrt_analysis.cli', 'replay', str(Path(files['bag']) / 'bag.mcap')],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    assert 're-simulation is bit-identical to the recording' in p.stdout


def test_replay_leaves_out_bad_recorded_messages_and_says_so(tmp_path):
    """NaN and off-grid messages in the recorded inputs (a hostile publisher beside the graph): left out,
    counted, named by topic and time; the replay runs on what the graph accepted."""
    import numpy as np
    from gmrt_bringup.bag import write_graph_bag
    from gmrt_bringup.replay import replay
    from gmrt_sim.graph_runner import GraphRunner
    from gmrt_sim.graph_scenario import load_scenario
    sc = load_scenario(SCEN).with_(duration=1.0)
    res = GraphRunner(sc).run()
    ref = res['command/reference']
    for k in ('t', 'tick', 'position'):
        ref[k] = np.concatenate([ref[k], ref[k][5:7]])          # two more at 0.25, 0.30 s: NaN, NaN
    ref['position'][-2:] = math.nan
    write_graph_bag(tmp_path / 'nan', res, sc)
    notes: list = []
    _, _, rows, _ = replay(tmp_path / 'nan', notes=notes)
    assert rows and all(r['identical'] for r in rows)
    assert any('command/reference: 2 recorded message(s) left out (first at t = 0.2500 s: position not finite'
               in n for n in notes), notes
    p = subprocess.run([sys.executable, '-m', 'gmrt_analysis.cli', 'replay', str(tmp_path / 'nan')],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0 and 'note: command/reference: 2 recorded message(s) left out' in p.stdout, p.stdout


def test_replay_survives_hostile_messages_on_the_compared_topics(tmp_path):
    """NaN duplicates of plant/measurement and a drive/current waveform of the wrong length (a hostile
    publisher beside the graph): compared on the closest message of each stamp, the rest counted, no crash."""
    import numpy as np
    from gmrt_bringup.bag import write_graph_bag
    from gmrt_sim.graph_runner import GraphRunner
    from gmrt_sim.graph_scenario import load_scenario
    sc = load_scenario(SCEN).with_(duration=1.0)
    res = GraphRunner(sc).run()
    m = res['plant/measurement']
    for k in m:
        m[k] = np.concatenate([m[k], m[k][10:13]])
    m['tacho_a'][-3:] = math.nan
    c = res['drive/current']
    c['current'] = np.array(list(c['current']) + [np.zeros(3)], dtype=object)
    for k in ('t', 'step', 'dt'):
        c[k] = np.concatenate([c[k], c[k][20:21]])
    write_graph_bag(tmp_path / 'hostile', res, sc)
    rc, out, err = run_gmrt(['replay', str(tmp_path / 'hostile')])
    assert rc == 0 and 're-simulation is bit-identical to the recording' in out, out + err
    assert 'note: plant/measurement.tacho_a: 3 message(s) sharing a stamp with another (the closest one compared)' in out
    assert 'note: drive/current.current: 1 message(s) sharing a stamp with another (the closest one compared); ' \
           '1 malformed message(s) left out' in out


def test_recover_rebuilds_a_cut_off_bag_that_replays(files, tmp_path):
    p = subprocess.run([sys.executable, '-m', 'gmrt_analysis.cli', 'bag', 'recover', files['trunc'], '--out',
                        str(tmp_path / 'rec')], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0 and 'recovered' in p.stdout, p.stderr
    p = subprocess.run([sys.executable, '-m', 'gmrt_analysis.cli', 'replay', str(tmp_path / 'rec')],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0 and 'bit-identical' in p.stdout, p.stdout + p.stderr


def test_replay_against_elevation_reports_the_final_limit_trip(tmp_path):
    """A run that starts at 0 deg replayed against elevation's 15-110 deg travel: the start outside the
    travel is a note, the final-limit trip a safety line, and the exit status fails."""
    from gmrt_bringup.bag import write_graph_bag
    from gmrt_sim.graph_runner import GraphRunner
    from gmrt_sim.graph_scenario import load_scenario
    sc = load_scenario(SCEN).with_(duration=1.0, test_input={'kind': 'velocity_step', 'amplitude': -1.0,
                                                              't0': 0.5})
    write_graph_bag(tmp_path / 'down', GraphRunner(sc).run(), sc)
    p = subprocess.run([sys.executable, '-m', 'gmrt_analysis.cli', 'replay', str(tmp_path / 'down'), '--against',
                        str(CONFIG / 'elevation.yaml')], capture_output=True, text=True, timeout=300)
    assert p.returncode == 1, p.stdout + p.stderr
    assert 'note: the run starts at 0 deg, outside the axis travel [15, 110] deg (limits.travel_min' in p.stdout
    assert re.search(r'safety: re-simulation: final limit LOW tripped .* at t = 0\.5\d\d s', p.stdout), p.stdout


def test_compare_reports_a_trip_and_fails(tmp_path):
    """Two runs of one downward velocity step, on azimuth and on elevation (start at 0 deg, below its travel):
    compare names the trip of run B with its time and fails; the figure and numbers are written."""
    from gmrt_bringup.bag import write_graph_bag
    from gmrt_common.params import load_params
    from gmrt_sim.graph_runner import GraphRunner
    from gmrt_sim.graph_scenario import load_scenario
    sc = load_scenario(SCEN).with_(duration=1.0, test_input={'kind': 'velocity_step', 'amplitude': -1.0,
                                                              't0': 0.5})
    write_graph_bag(tmp_path / 'az', GraphRunner(sc).run(), sc)
    el = sc.with_(params=load_params(CONFIG / 'elevation.yaml'))
    write_graph_bag(tmp_path / 'el', GraphRunner(el).run(), el)
    rc, out, err = run_gmrt(['compare', str(tmp_path / 'az'), str(tmp_path / 'el'), '--out', str(tmp_path / 'cmp')])
    assert rc == 1, out + err
    assert re.search(r'safety: B: final limit LOW tripped .* at t = 0\.5\d\d s', out), out
    assert 'safety: A' not in out
    assert (tmp_path / 'cmp' / 'compare.png').stat().st_size > 10000 and (tmp_path / 'cmp' / 'compare.json').exists()


def test_a_dead_node_is_named_with_why():
    from gmrt_bringup.up import exit_reason
    assert exit_reason(-9).startswith('killed from outside gmrt up (kill -9), or by the kernel when memory ran out')
    assert 'SIGKILL, exit status -9' in exit_reason(-9)
    assert exit_reason(2) == 'refused its configuration [exit status 2]'
    assert 'segmentation fault' in exit_reason(-11)


def _node_stops_cleanly(sig: int, delay: float, tmp_path: Path) -> tuple[int, str]:
    log = tmp_path / f'node-{sig}-{delay}.log'
    with open(log, 'w') as fh:
        p = subprocess.Popen([ROS2, 'run', 'gmrt_plant', 'plant', '--ros-args', '--params-file', str(AZ)],
                             stdout=fh, stderr=subprocess.STDOUT)
        t0 = time.monotonic()
        if delay < 0:          # wait until it is up and spinning ("up: lockstep, parameters from ...")
            while time.monotonic() - t0 < 120 and 'up: lockstep' not in log.read_text() and p.poll() is None:
                time.sleep(0.2)
            time.sleep(1.0)
        else:                  # while it loads: the node's python has started on its imports (numpy is in)
            while time.monotonic() - t0 < 120 and p.poll() is None and not loading(p.pid, 'lib/gmrt_plant/plant'):
                time.sleep(0.02)
            time.sleep(delay)
        p.send_signal(sig)
        try:
            rc = p.wait(timeout=60)
        except subprocess.TimeoutExpired:
            p.send_signal(signal.SIGUSR1)      # the node's threads' stacks into its log (faulthandler)
            time.sleep(1.0)
            p.kill()
            rc = p.wait()
            return rc, log.read_text() + '\n(hung)'
    return rc, log.read_text()


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_ctrl_c_and_sigterm_of_a_ros2_run_node_end_it_cleanly(sig, tmp_path):
    """While it loads (its imports under way) and while it runs: no traceback, no RCLError; the status says
    how it ended (0: stopped while running; 130 / -15: interrupted / terminated while loading)."""
    for delay in (0.2, -1):
        rc, out = _node_stops_cleanly(sig, delay, tmp_path)
        assert 'Traceback' not in out and 'RCLError' not in out and '(hung)' not in out, out
        assert rc in ((0, 130) if sig == signal.SIGINT else (0, -signal.SIGTERM)), (delay, rc, out)
        if delay < 0:
            assert rc == 0, out


def test_conform_keep_names_keep_not_out(files, results):
    """The refused --keep is named as --keep (the dispatcher's generic line named --out)."""
    for cid in ('conform-keep-file', 'conform-keep-not-empty'):
        assert '--out' not in results[cid][2], results[cid]


def test_the_docs_table_lists_every_case():
    text = DOC.read_text()
    missing = [c.id for c in CASES if f'`{c.id}`' not in text]
    assert not missing, f'docs/bad_inputs.md lacks {missing}: regenerate it with python {Path(__file__).name}'


def markdown() -> str:
    """The docs table from the actual messages (paths of the temporary workspace shown as <file>)."""
    rows = ['| case | bad input | command | exit | message |', '|---|---|---|---|---|']
    with tempfile.TemporaryDirectory() as d:
        files = _workspace(Path(d))
        res = run_cases(CASES, files)
        for c in CASES:
            rc, out, err = res[c.id]
            line = next((ln for ln in err.splitlines() if ln.strip() and not ln.startswith('[ERROR]')), '')
            shown = line.replace(d + '/', '').replace(str(ROOT) + '/', '')
            cmd = ' '.join(a.replace(d + '/', '').replace(str(ROOT) + '/', '') for a in _argv(c, files))
            rows.append(f'| `{c.id}` | {c.what} | `{cmd}` | {rc} | {shown.replace("|", chr(92) + "|")} |')
    return '\n'.join(rows)


if __name__ == '__main__':
    print(markdown())
