"""``experiment``: run the paper's experiment as a node graph, record it, report it.

Starts plant, trajectory and controller as separate processes (through ``ros2 run`` when it
is available, else the installed executables) or composed in one process (--composed),
records every topic into a rosbag2 MCAP bag (``ros2 bag record`` when installed, else the
built-in recorder in this process), waits until the graph is connected, starts the plant,
shows progress, stops everything and writes figures, metrics.json and report.md.

Output: runs/<name>/ with parameters.yaml (every node's resolved values), bag/, logs/,
run.json (samples, wall time, real-time factor, exit codes, the plant's loop statistics),
fig4..fig8 PNGs, metrics.json and report.md.

Unless set already, ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST and a free ROS_DOMAIN_ID are
used, for this process and every child; discovery settings you give (range, static peers,
domain) are kept and printed. --external NODE[,NODE]: those nodes run elsewhere;
experiment waits for them, compares the parameters that define the experiment with the
run's and sets the run control it needs, through their parameter services. --namespace
NS: the graph in /NS, so that runs in namespaces of their own share a domain. Exit codes:
0 done, 1 a node failed or the graph stalled, 2 bad parameters or arguments (an external
node with other values), 130 interrupted.
"""
from __future__ import annotations

import argparse
import contextlib
import datetime
import faulthandler
import json
import os
import re
import signal
import sys
from pathlib import Path
from typing import Any

from scara_smc import entry
from scara_smc.experiment.external import ParameterMismatch
from scara_smc.experiment.plan import (
    NODE_EXECUTABLES,
    ExperimentError,
    as_run,
    resolve,
    size_check,
    write_parameter_file,
)
from scara_smc.experiment.processes import Interrupted, raise_interrupted, runaway_reports
from scara_smc.experiment.run import run
from scara_smc.names import STACKS_SIGNAL
from scara_smc.nodes.ros_env import (
    DomainInUse,
    lock_given_domain_id,
    remove_stale_shm_segments,
    use_discovery_profile,
    use_localhost_ros,
)
from scara_smc.params import errors
from scara_smc.params.arguments import add_parameter_arguments, at_least
from scara_smc.params.node_parameters import PlantNodeParameters
from scara_smc.records.files import WriteFailed, write_text_atomically


def main(argv: list[str] | None = None) -> int:
    """Interrupted (SIGINT, SIGTERM) before the run: one line, nothing left behind."""
    previous = {s: signal.signal(s, raise_interrupted) for s in (signal.SIGINT, signal.SIGTERM)}
    faulthandler.register(STACKS_SIGNAL, all_threads=True)  # as the nodes: kill -USR1 PID
    try:
        if signum := entry.signal_received():  # taken before, its exception swallowed
            raise_interrupted(signum, None)
        return _main(argv)
    except Interrupted as why:
        print(f'\nexperiment: interrupted ({why}) before the run started; nothing was started',
              file=sys.stderr)
        return 130
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)


def _arguments(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog='experiment', description=__doc__.split('\n\n')[0])
    add_parameter_arguments(parser)
    parser.add_argument('--name', help='run name (default: the date and time)')
    parser.add_argument('--runs-dir', type=Path, default=Path('runs'),
                        help='folder of run folders (default: ./runs)')
    parser.add_argument('--composed', action='store_true',
                        help='run every node of the graph in one process on one executor')
    parser.add_argument('--launcher', choices=['auto', 'ros2', 'executables'], default='auto',
                        help='how to start nodes (auto: ros2 run when available)')
    parser.add_argument('--recorder', choices=['auto', 'builtin', 'ros2bag'], default='auto',
                        help='auto: ros2 bag record when ros2 is used, else the built-in one')
    parser.add_argument('--timeout', type=at_least(0.001, float), default=600.0,
                        help='wall-clock limit of the run once started, s (default 600)')
    parser.add_argument('--external', type=_external_nodes, default=(), metavar='NODE[,NODE]',
                        help='nodes that run elsewhere (another host), started there with '
                             "the run's parameters.yaml; experiment starts the rest, waits "
                             'for them and checks their parameters')
    parser.add_argument('--external-timeout', type=at_least(0.001, float), default=120.0,
                        help='s to wait for the external nodes (default 120)')
    parser.add_argument('--namespace', type=_namespace, default='', metavar='NS',
                        help="the graph's ROS namespace (its nodes started with -r __ns:=/NS, "
                             'the lock-step clock /NS/clock): several runs share one domain, '
                             'each in a namespace of its own')
    parser.add_argument('--no-report', action='store_true', help='record only')
    parser.add_argument('--no-animation', action='store_true',
                        help='report without animation.gif (for long runs)')
    parser.add_argument('--quiet', action='store_true', help='no progress output')
    return parser.parse_args(argv)


def _namespace(text: str) -> str:
    """'/arm1' from 'arm1' or '/arm1' (a ROS namespace: tokens of letters, digits and _,
    not starting with a digit); '' for the root."""
    name = '/' + text.strip('/')
    if name == '/':
        return ''
    if not re.fullmatch(r'(/[A-Za-z_][A-Za-z0-9_]*)+', name):
        raise argparse.ArgumentTypeError(f'{text!r}: not a ROS namespace (tokens of letters, '
                                         'digits and _ separated by /, none starting with a '
                                         'digit)')
    return name


def _external_nodes(text: str) -> tuple[str, ...]:
    nodes = tuple(n.strip() for n in text.split(',') if n.strip())
    unknown = [n for n in nodes if n not in NODE_EXECUTABLES]
    if unknown or not nodes:
        raise argparse.ArgumentTypeError(
            f"{', '.join(unknown) or text!r}: not a node of the graph; nodes: "
            + ', '.join(NODE_EXECUTABLES))
    return nodes


class Refused(Exception):
    """The run cannot start; the text says why (exit code 2)."""


def _prepare(args) -> tuple[dict[str, dict[str, Any]], Path]:
    """The run's values and its new folder with parameters.yaml, or Refused."""
    try:
        values = as_run(resolve(args.params_file, dict(args.overrides), args.namespace),
                        args.namespace)
    except (errors.ParameterError, FileNotFoundError) as error:
        raise Refused(str(error)) from None
    if args.namespace and args.recorder == 'ros2bag' and PlantNodeParameters.from_values(
            values['plant']).time_mode == 'lock_step':
        raise Refused("--recorder ros2bag and --namespace exclude each other in lock-step (ros2 "
                      "bag record --use-sim-time reads /clock; the plant's clock is "
                      f'{args.namespace}/clock): use --recorder builtin')
    run_dir = args.runs_dir / (args.name or datetime.datetime.now().strftime('%Y%m%d-%H%M%S'))
    if run_dir.exists():
        raise Refused(f'{run_dir} exists; choose another --name')
    problem, note = size_check(values, run_dir, args.timeout)
    if problem:
        raise Refused(problem)
    if note and not args.quiet:
        print(f'experiment: {note}', file=sys.stderr)
    try:
        lock_given_domain_id(namespace=args.namespace)
    except (DomainInUse, ValueError) as error:  # held by another run, or not a domain id
        raise Refused(str(error)) from None
    try:
        run_dir.mkdir(parents=True)
        write_parameter_file(values, run_dir / 'parameters.yaml', args.namespace)
    except OSError as error:
        raise Refused(f'cannot write the run folder {run_dir}: '
                      f'{error.strerror or error}') from None
    return values, run_dir


def loop_verdict(values: dict[str, dict[str, Any]], facts: dict[str, Any],
                 record) -> list[str]:
    """What failed in the run's loop (scara_smc.rt.loop_verdict): the plant's figures, and
    the tracking error measured from ``record`` (the run's bag, None if unreadable); empty
    when it held."""
    from scara_smc.records.bag_analysis import tracking_error_max
    from scara_smc.rt.loop_verdict import LoopCriteria, loop_failures
    error = None if record is None else tracking_error_max(record, values)
    facts['tracking_error_max_m'] = error
    return loop_failures(LoopCriteria.of(values['plant']), facts['time_mode'] == 'real_time',
                         facts['plant_loop'], error, facts['runaway'])


def _read_run_record(run_dir: Path):
    """The run's bag, read once for the verdict and the report; None (with a line saying
    why) when it cannot be read."""
    from scara_smc.records.bag_analysis import read_record
    from scara_smc.records.bag_reading import BagError
    try:
        return read_record(run_dir / 'bag')
    except (BagError, OSError, ValueError) as error:
        print(f'experiment: the bag cannot be read: {error}', file=sys.stderr)
        return None


def _report(args, run_dir: Path, facts: dict[str, Any], values, references=None) -> int:
    """run.json, the warnings of the run, then the report (``references``: the claims'
    ReferenceJob, if started); the exit code."""
    record = _read_run_record(run_dir)
    failures = facts['loop_failures'] = loop_verdict(values, facts, record)
    write_text_atomically(run_dir / 'run.json', json.dumps(facts, indent=2) + '\n')
    if facts['missing_messages']:
        from scara_smc.nodes.qos import REAL_TIME_HISTORY_DEPTH
        print('experiment: warning: the bag misses messages the nodes published (real time '
              f'keeps the last {REAL_TIME_HISTORY_DEPTH} per topic for a subscriber that falls '
              'behind): '
              + ', '.join(f'{t} {n}' for t, n in facts['missing_messages'].items()),
              file=sys.stderr)
    failed = {n: c for n, c in facts['exit_codes'].items() if c != 0}
    if failed:
        print(f'experiment: node(s) exited with errors: {failed} (logs in {run_dir}/logs)',
              file=sys.stderr)
        return 1
    verdict = ('experiment: the loop failed: ' + '; '.join(failures)
               + f' (run.json in {run_dir})') if failures else ''
    if args.no_report:
        print(f'experiment: bag in {run_dir / "bag"}')
        if verdict:
            print(verdict, file=sys.stderr)
        return 1 if failures else 0
    from scara_smc.records.report import summary_lines, write_report
    if record is None:
        print(verdict, file=sys.stderr)
        return 1
    try:
        result = write_report(run_dir / 'bag', run_dir, extra={'run': facts},
                              animation=not args.no_animation, references=references,
                              record=record)
    except ValueError as error:  # a bag that holds no run to measure
        print(f'experiment: no report: {error}', file=sys.stderr)
        if verdict:
            print(verdict, file=sys.stderr)
        return 1
    print(f"experiment: {facts['samples']} samples in {facts['wall_time_s']:.2f} s "
          f"({facts['real_time_factor']:.2f}x real time)")
    for line in summary_lines(result):
        print('  ' + line)
    print(f'  outputs: {run_dir}/ (report.md, metrics.json, fig4..fig8 PNG, bag/, logs/)')
    if verdict:
        print(verdict, file=sys.stderr)
    return 1 if failures else 0


def _main(argv: list[str] | None) -> int:
    args = _arguments(argv)
    if args.external and args.composed:
        print('experiment: --external and --composed exclude each other', file=sys.stderr)
        return 2
    try:
        values, run_dir = _prepare(args)
    except Refused as why:
        print(f'experiment: {why}', file=sys.stderr)
        return 2
    use_localhost_ros(os.environ)
    use_discovery_profile(os.environ)
    remove_stale_shm_segments()
    with contextlib.ExitStack() as jobs:
        return _run_and_report(args, values, run_dir, jobs)


def _run_and_report(args, values, run_dir: Path, jobs: contextlib.ExitStack) -> int:
    """The run, then its report; the exit code. When the loop has ended, the claims'
    reference simulations start in a process of their own and matplotlib is imported in a
    thread, beside the nodes' stop and the bag's close (``jobs`` ends that process when the
    report does not take it)."""
    references = []

    def loop_ended() -> None:
        if not args.no_report:
            from scara_smc.records.figures import warm_up
            from scara_smc.sim.claims import ReferenceJob
            references.append(jobs.enter_context(ReferenceJob(values)))
            warm_up()

    try:
        facts = run(args, values, run_dir, loop_ended)
    except ParameterMismatch as error:
        print(f'\nexperiment: {error}', file=sys.stderr)
        return 2
    except Interrupted as why:
        bag = run_dir / 'bag'
        what = ('bag closed' if (bag / 'metadata.yaml').is_file() else
                'the bag was cut (bag_recover reads it)' if bag.exists() else 'no bag written')
        print(f'\nexperiment: interrupted ({why}); children stopped, {what}: {run_dir}',
              file=sys.stderr)
        return 130
    except ExperimentError as error:
        print(f'\nexperiment: {error}', file=sys.stderr)
        write_failure(run_dir, str(error))
        return 1
    try:
        return _report(args, run_dir, facts, values, references[0] if references else None)
    except Interrupted as why:
        print(f'\nexperiment: interrupted ({why}) while writing the report; the run and its '
              f'bag are complete: report {run_dir / "bag"} -o {run_dir} writes it again',
              file=sys.stderr)
        return 130
    except WriteFailed as error:  # a disk that filled after the run: the bag is complete
        print(f'\nexperiment: {error}; the run and its bag are complete: report '
              f'{run_dir / "bag"} -o DIR writes the report where there is room', file=sys.stderr)
        return 1


def write_failure(run_dir: Path, failure: str) -> None:
    """run.json of a run that stopped early: why, and what the watchdogs reported."""
    try:
        (run_dir / 'run.json').write_text(json.dumps(
            {'failure': failure, 'loop_failures': [failure],
             'runaway': runaway_reports(run_dir)}, indent=2) + '\n')
    except OSError:
        pass



if __name__ == '__main__':
    raise SystemExit(main())
