"""Imports run one way, from the ground floor up.

Every ``import`` of a workspace package in a package's sources (tests excluded,
imports inside functions included) must go to a package on a lower floor, and
must be declared in the importing package's ``package.xml`` (so colcon builds
in the same order the imports run). Controllers are found by name through
``gmrt_common.controllers`` (entry points), never imported from below.
"""
import ast
import xml.etree.ElementTree as ET
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / 'src'

#: the building, ground floor first; a package may import only from floors below its own
FLOORS = {
    'gmrt_msgs': 0, 'gmrt_common': 0,
    'gmrt_plant': 1,               # mechanics, motor, wind
    'gmrt_sweep': 1,               # the sweep engine (Dask / serial, Parquet): knows nothing of the physics
    'gmrt_truth': 1,               # the independent truth: its own model; only the ground floor's parameter loader
    'gmrt_velocity_loop': 2,       # card, MCC current loop, amplifier (drives the plant's motor)
    'gmrt_position_loop': 3,       # servo computer, command sources
    'gmrt_sim': 4,                 # assembled analog model, batch simulator, in-process graph runner
    'gmrt_lqg': 5,                 # optimal controllers (margins on the analog model, compared in the simulator)
    'gmrt_analysis': 6,            # frequency responses, reports, benchmarks, the `gmrt` dispatcher
    'gmrt_bringup': 7, 'gmrt_doctor': 7,
    'gmrt_study': 7,               # studies on the simulated axis (wind, fleet) on the sweep engine
    'gmrt_sysid': 8,               # identification from measured data, model reduction (uses the doctor's engine)
}


def _imports(pkg: str) -> dict[str, list[str]]:
    """{imported workspace package: ['file:line', ...]} of a package's non-test sources."""
    out: dict[str, list[str]] = {}
    for f in sorted((SRC / pkg / pkg).rglob('*.py')):
        tree = ast.parse(f.read_text(), str(f))
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                mods = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                mods = [node.module]
            else:
                continue
            for m in mods:
                top = m.split('.')[0]
                if top in FLOORS and top != pkg:
                    out.setdefault(top, []).append(f'{f.relative_to(ROOT)}:{node.lineno}')
    return out


def _declared(pkg: str) -> set[str]:
    tree = ET.parse(SRC / pkg / 'package.xml')
    tags = ('depend', 'exec_depend', 'build_depend', 'build_export_depend')
    return {e.text.strip() for t in tags for e in tree.getroot().iter(t) if e.text}


def test_every_package_has_a_floor():
    pkgs = {p.parent.name for p in SRC.glob('*/package.xml')}
    assert pkgs == set(FLOORS), f'packages without a floor or gone: {pkgs ^ set(FLOORS)}'


def test_imports_run_from_the_ground_floor_up():
    wrong = []
    for pkg, floor in FLOORS.items():
        if not (SRC / pkg / pkg).is_dir():
            continue
        for dep, where in _imports(pkg).items():
            if FLOORS[dep] >= floor:
                wrong.append(f'{pkg} (floor {floor}) imports {dep} (floor {FLOORS[dep]}) at {", ".join(where)}')
    assert not wrong, '\n'.join(wrong)


def test_every_import_is_declared_in_package_xml():
    missing = []
    for pkg in FLOORS:
        if not (SRC / pkg / pkg).is_dir():
            continue
        declared = _declared(pkg)
        for dep, where in _imports(pkg).items():
            if dep not in declared:
                missing.append(f'{pkg}/package.xml does not declare {dep} (imported at {where[0]})')
    assert not missing, '\n'.join(missing)


def test_package_xml_dependencies_point_down():
    up = [f'{pkg} depends on {dep}' for pkg in FLOORS for dep in _declared(pkg)
          if dep in FLOORS and FLOORS[dep] >= FLOORS[pkg]]
    assert not up, '\n'.join(up)


def test_controllers_are_found_by_name():
    """position_loop and lqg come from their packages' entry points, through the ground floor's registry."""
    from gmrt_common import controllers
    from gmrt_common.graph import HoldController, make_controller
    known = controllers.available()
    assert known['position_loop'] == 'gmrt_position_loop.position_loop:PositionLoop'
    assert known['lqg'] == 'gmrt_lqg.controller:LqgController'
    from gmrt_common.params import load_params
    p = load_params(ROOT / 'config' / 'azimuth.yaml')
    assert type(make_controller('lqg', p)).__name__ == 'LqgController'
    assert isinstance(make_controller('my_outside_controller', p), HoldController)
