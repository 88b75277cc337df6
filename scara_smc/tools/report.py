"""``report BAG``: the paper's Figs. 4-8, metrics.json and report.md from an experiment bag.

Works on a bag recorded by the experiment tool (which stores the run's parameters in the
bag's metadata) or by ``ros2 bag record`` (pass the parameter files the run used with
--params-file, else the package defaults are assumed).

The figures (PNG, the paper's Figs. 4-8 in its order) are scara_smc.records.figures';
metrics.json and report.md scara_smc.records.report's.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from scara_smc.params.arguments import add_parameter_arguments
from scara_smc.records.report import summary_lines, write_report


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog='report', description='Figures 4-8, metrics.json and report.md from a bag.')
    parser.add_argument('bag', type=Path, help='rosbag2 folder (MCAP or sqlite3)')
    parser.add_argument('-o', '--output', type=Path,
                        help='output folder (default: the folder holding the bag)')
    add_parameter_arguments(parser)
    parser.add_argument('--no-animation', action='store_true',
                        help='skip animation.gif (its cost is in metrics.json: report_timing)')
    parser.add_argument('--animation-speed', type=float, default=1.0,
                        help='playback speed of the animation: 1 real time (default), '
                             '0.25 four times slower')
    args = parser.parse_args(argv)
    out = args.output or args.bag.resolve().parent
    try:
        result = write_report(args.bag, out, args.params_file, dict(args.overrides),
                              animation=not args.no_animation,
                              animation_speed=args.animation_speed)
    except ValueError as error:  # a bag that cannot be read or holds no experiment
        print(f'report: {error}', file=sys.stderr)
        return 2
    except OSError as error:  # a full disk, an output folder it may not write
        print(f'report: {error}', file=sys.stderr)
        return 1
    if result['loop_failures']:
        print('report: the loop failed: ' + '; '.join(result['loop_failures']), file=sys.stderr)
    for problem in result['problems']:
        print(f'report: warning: {problem}', file=sys.stderr)
    if result['assumed_parameters']:
        print('report: warning: the bag does not hold the parameters of '
              + ', '.join(result['assumed_parameters']) + ': '
              + ('the given files and --set values' if args.params_file or args.overrides
                 else 'the package defaults') + ' are assumed for them', file=sys.stderr)
    for line in summary_lines(result):
        print(line)
    print(f'report: {out / "report.md"}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
