"""`gmrt bench sweep` on a tiny sweep: the three legs (cluster, serial, plain processes) and the
figures derived from them. No timing is checked, only that each is there and consistent."""
import json
import math


def test_bench_sweep_reports_the_machine_ceiling(capsys):
    from gmrt_study.bench import main
    assert main(['--runs', '6', '--duration', '40', '--workers', '2', '--json']) == 0
    res = json.loads(capsys.readouterr().out)
    assert res['identical'] is True
    assert res['order'] == ['local_cluster', 'serial', 'machine']
    eng = res['engines']
    assert eng['local_cluster']['workers'] == 2 and eng['machine']['processes'] == 2
    assert eng['local_cluster']['start_method'] in ('fork', 'spawn')
    assert len(eng['machine']['s_per_run_each']) == 2 and all(s > 0 for s in eng['machine']['s_per_run_each'])
    assert all(eng[k]['s_per_run'] > 0 for k in eng)
    for k in ('serial', 'local_cluster', 'machine'):
        assert res['runs_per_minute'][k] == eng[k]['runs_per_minute'] > 0
    assert math.isclose(res['speedup'], res['runs_per_minute']['local_cluster'] / res['runs_per_minute']['serial'])
    assert math.isclose(res['machine_speedup'], res['runs_per_minute']['machine'] / res['runs_per_minute']['serial'])
    assert math.isclose(res['engine_efficiency'], res['speedup'] / res['machine_speedup'])
    assert res['overhead_fraction'] == eng['local_cluster']['overhead_fraction']
