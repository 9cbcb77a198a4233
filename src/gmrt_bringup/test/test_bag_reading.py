"""What replay and compare read off a recorded run: limit hits, second publishers (no graph)."""
import math

import numpy as np

from gmrt_bringup.bag_inputs import has_trip, safety_lines
from gmrt_bringup.replay import compare_results
from gmrt_plant.interlocks import INTERLOCK_CURRENT_LIMIT, INTERLOCK_FINAL_LIMIT_LOW


def _run(n=2001, hit_at=601):
    """A 10 s run: plant/measurement every 5 ms, plant/state every 10 ms (the graph's rates)."""
    t = np.arange(n) * 0.005
    bits = np.zeros(n, np.int64)
    bits[hit_at] = INTERLOCK_CURRENT_LIMIT                  # one exchange interval, on an odd sample
    ts = t[::2]
    return {'plant/measurement': {'t': t, 'interlock': bits, 'encoder_angle': np.full(n, math.radians(2.0)),
                                  'step': np.arange(n)},
            'plant/state': {'t': ts, 'interlock': bits[::2], 'theta_c': np.full(ts.size, math.radians(2.0))}}


def test_a_current_limit_hit_of_one_interval_is_named():
    # `gmrt up ... position_step --controller lqg`: an 80 A hit at 3.005 s that plant/state never showed
    run = _run()
    assert not run['plant/state']['interlock'].any()
    (line,) = safety_lines(run, 'recording')
    assert line.startswith('recording: current limit hit (') and 't = 3.005 s' in line and '2 deg' in line
    assert not has_trip(run)                      # a hit is information, not a trip


def test_a_latched_trip_comes_from_plant_state_and_a_second_publisher_is_not_read():
    run = _run()
    run['plant/state']['interlock'][300:] = INTERLOCK_FINAL_LIMIT_LOW
    # a second publisher's measurement with a stamp of the graph's own and every bit set
    # and one with a stamp of its own off the plant's grid (the hostile publisher's +2 ms)
    me = run['plant/measurement']
    me['t'] = np.r_[me['t'], 1.0, 1.502]
    me['interlock'] = np.r_[me['interlock'], 255, 255]
    me['encoder_angle'] = np.r_[me['encoder_angle'], 0.0, 0.0]
    me['step'] = np.r_[me['step'], 200, 300]
    lines = safety_lines(run, 'r')
    # in time order: the trip at 3.000 s (plant/state), the hit at 3.005 s; nothing of the 255s
    assert [ln.split(' (')[0] for ln in lines] == ['r: final limit LOW tripped', 'r: current limit hit']
    assert has_trip(run)


def test_a_second_publisher_in_the_second_run_is_not_compared():
    """`gmrt compare CLEAN FLOODED`: of two messages with one stamp in B, the one closest to A's."""
    t = np.arange(100) * 0.005
    a = {'drive/current': {'t': t, 'current': np.sin(t)}}
    tb = np.r_[t[10:20], t]                         # the hostile ones first at their stamps
    vb = np.r_[np.full(10, 1e300), np.sin(t)]
    order = np.argsort(tb, kind='stable')
    b = {'drive/current': {'t': tb[order], 'current': vb[order]}}
    (row,) = compare_results(a, b, (('drive/current', 'current', 'A'),))
    assert row['identical'] and row['duplicates'] == 10 and row['max_abs'] == 0.0


def test_key_figures_of_a_cut_off_recording_are_over_the_time_both_runs_have():
    """A recovered bag of a killed run against its full re-simulation: 28.48 against 28.5 arcsec RMS, with the
    re-simulation bit-identical over the common time: the figures were over different spans."""
    from gmrt_bringup.replay import key_figures
    t = np.arange(0.0, 10.0, 0.01)
    err = np.where(t < 5.0, 1.0, 3.0) / 206264.80624709636          # 1 arcsec, then 3
    full = {'command/reference': {'t': t[::10], 'position': np.zeros(100)},
            'plant/state': {'t': t, 'theta_c': err, 'current': np.where(t < 5.0, 1.0, 50.0)}}
    assert key_figures(full, 4.0) == {'pointing_error_rms_arcsec': 1.0, 'pointing_error_peak_arcsec': 1.0,
                                      'peak_current_A': 1.0}
    assert key_figures(full)['peak_current_A'] == 50.0


def test_second_publishers_in_both_runs_are_paired_by_their_closest_values():
    t = np.arange(10) * 0.005
    a = {'drive/current': {'t': np.r_[t, t[3]], 'current': np.r_[np.ones(10), 7.0]}}
    b = {'drive/current': {'t': np.r_[t[3], t], 'current': np.r_[9.0, np.ones(10)]}}
    for run in (a, b):
        o = np.argsort(run['drive/current']['t'], kind='stable')
        run['drive/current'] = {k: v[o] for k, v in run['drive/current'].items()}
    (row,) = compare_results(a, b, (('drive/current', 'current', 'A'),))
    assert row['identical'], row


def test_a_recorder_killed_mid_run_loses_at_most_the_last_second(tmp_path, monkeypatch):
    """The bag writer writes a whole chunk through to the file every second of sim time (rosbags kept
    up to 1 MiB in memory: a recorder killed with SIGKILL 5 s into a paced run left a 0-byte MCAP)."""
    from pathlib import Path
    import shutil
    from gmrt_bringup import bag
    from gmrt_sim.graph_runner import GraphRunner
    from gmrt_sim.graph_scenario import load_scenario
    root = Path(__file__).resolve().parents[3]
    sc = load_scenario(root / 'config' / 'scenarios' / 'velocity_step.yaml').with_(duration=3.5)
    run = GraphRunner(sc).run()
    monkeypatch.setattr(bag.BagWriter, 'close', lambda self: self.path)     # the recorder never closes it
    bag.write_graph_bag(tmp_path / 'run', run, sc)
    partial = tmp_path / 'run.partial'
    killed = tmp_path / 'killed.partial'
    shutil.copytree(partial, killed)          # the files as a SIGKILL leaves them (nothing more flushed)
    monkeypatch.undo()
    out = bag.recover(killed, tmp_path / 'recovered')
    got = bag.read_bag(out, ['/plant/measurement'])['plant/measurement']['t']
    assert got.size and got[-1] >= 2.5, got[-1:]


def test_a_recording_killed_before_its_first_clock_message_is_recovered(tmp_path, monkeypatch):
    """What was flushed holds measurements but no /clock yet: how far sim time got is the last message
    (it was a ValueError traceback)."""
    from pathlib import Path
    import shutil
    from gmrt_bringup import bag
    from gmrt_sim.graph_runner import GraphRunner
    from gmrt_sim.graph_scenario import load_scenario
    root = Path(__file__).resolve().parents[3]
    sc = load_scenario(root / 'config' / 'scenarios' / 'velocity_step.yaml').with_(duration=2.5)
    run = GraphRunner(sc).run()
    late = run['plant/state']['t'] > 2.2                  # /clock (from plant/state) only after 2.2 s
    run['plant/state'] = {k: np.asarray(v)[late] for k, v in run['plant/state'].items()}
    monkeypatch.setattr(bag.BagWriter, 'close', lambda self: self.path)
    bag.write_graph_bag(tmp_path / 'run', run, sc)
    shutil.copytree(tmp_path / 'run.partial', tmp_path / 'killed.partial')
    monkeypatch.undo()
    out = bag.recover(tmp_path / 'killed.partial', tmp_path / 'recovered')
    status = bag.bag_custom_data(out)['status']
    assert 'recovered from an interrupted recording' in status and 'sim_time: 2.' in status, status
