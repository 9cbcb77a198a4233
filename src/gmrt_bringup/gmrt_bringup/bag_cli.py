"""`gmrt bag info BAG` and `gmrt bag recover BAG [--out DIR]`: look into a bag, rebuild a cut-off one.

``info`` prints how the bag was made (scenario, parameter file, version, how the
recording ended) and each topic with its message count and time span (sim s).
``recover`` rebuilds a finished bag from a recording whose recorder was killed
(``BAG.partial``) or whose storage file was cut off: every complete record, the
original custom data, written as ``BAG.recovered`` (or ``--out``).
"""
from __future__ import annotations

import argparse
import sys

__all__ = ['main', 'info_lines']


def info_lines(path) -> list[str]:
    """What `gmrt bag info` prints (BagError if the bag cannot be read)."""
    from gmrt_common import yamlio
    from gmrt_bringup.bag import bag_custom_data, read_bag
    custom = bag_custom_data(path)
    data = read_bag(path)
    lines = [f'bag {path}']
    scen = yamlio.safe_load(custom['scenario']) if 'scenario' in custom else None
    if isinstance(scen, dict):
        lines.append(f'  scenario {scen.get("name")}: {scen.get("duration")} s, controller {scen.get("controller")}, '
                     f'parameters {scen.get("params")}')
    else:
        lines.append('  no gmrt up scenario in its custom data (not recorded by gmrt up --record)')
    if 'version' in custom:
        lines.append(f'  recorded by gmrt-servo {custom["version"]}')
    status = yamlio.safe_load(custom['status']) if 'status' in custom else None
    if isinstance(status, dict):
        lines.append(f'  ended: {status.get("ended")} at {status.get("sim_time")} s of sim time')
    lines.append(f'  {"topic":28s} {"messages":>9s}  {"first (s)":>10s} {"last (s)":>10s}')
    for topic in sorted(data):
        t = data[topic]['t']
        lines.append(f'  {topic:28s} {len(t):9d}  {t[0]:10.3f} {t[-1]:10.3f}')
    return lines


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog='gmrt bag', description=__doc__.split('\n\n')[0])
    sub = ap.add_subparsers(dest='verb', required=True, metavar='{info,recover}')
    i = sub.add_parser('info', help='scenario, status and topics of a bag',
                       description='how a bag was made and each topic with its message count and time span')
    i.add_argument('bag', help='bag directory (or its .mcap / .db3 file)')
    r = sub.add_parser('recover', help='rebuild a bag from an interrupted or cut-off recording',
                       description='rebuild a finished bag from BAG.partial (recorder killed) or a bag whose '
                                   'storage file was cut off: every complete record and the original custom data')
    r.add_argument('bag', help='BAG.partial directory, a damaged bag directory, or its .mcap / .db3 file')
    r.add_argument('--out', metavar='DIR', help='the rebuilt bag (default: BAG.recovered beside it)')
    args = ap.parse_args(argv)
    from gmrt_bringup.bag import BagError, read_bag, recover
    try:
        if args.verb == 'info':
            print('\n'.join(info_lines(args.bag)))
            return 0
        out = recover(args.bag, args.out)
        n = sum(len(v['t']) for v in read_bag(out).values())
        print(f'recovered {n} messages into {out}')
        return 0
    except BagError as exc:
        print(f'gmrt bag {args.verb}: {exc}', file=sys.stderr)
        return 2


if __name__ == '__main__':
    sys.exit(main())
