"""ROS domain reservations and the one graph a domain runs (gmrt_common.domain)."""
import os
import subprocess
import sys

from gmrt_common.domain import claim_graph


def test_a_domain_runs_one_graph_and_the_claim_ends_with_its_process(tmp_path, monkeypatch):
    monkeypatch.setenv('GMRT_DOMAIN_LOCKS', str(tmp_path))
    holder = subprocess.Popen([sys.executable, '-c', (
        'import sys, time; from gmrt_common.domain import claim_graph\n'
        'fd, who = claim_graph(7, "gmrt up demo"); print(fd is not None, flush=True); time.sleep(60)')],
        stdout=subprocess.PIPE, text=True, env=dict(os.environ))
    try:
        assert holder.stdout.readline().strip() == 'True'
        fd, who = claim_graph(7, 'second')
        assert fd is None and who == f'gmrt up demo (pid {holder.pid})'
        fd8, _ = claim_graph(8, 'another domain')                 # other domains stay free
        assert fd8 is not None
        os.close(fd8)
    finally:
        holder.kill()
        holder.wait()
    fd, who = claim_graph(7, 'after the first ended')                # the kernel dropped the flock
    assert fd is not None and who == ''
    os.close(fd)
