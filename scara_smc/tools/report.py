"""``report BAG``: the paper's Figs. 4-8, metrics.json and report.md from an experiment bag.

Works on a bag recorded by the experiment tool (which stores the run's parameters in the
bag's metadata) or by ``ros2 bag record`` (pass the parameter files the run used with
--params-file, else the package defaults are assumed).

Figures (PNG), in the paper's order:
  fig4_path.png               reference and actual tip path in the x-y plane, mm
  fig5_velocity_references.png   x and y velocity references, m/s
  fig6_control_forces.png     task-space forces Fx, Fy, N
  fig7_joint_torques.png      base and elbow torque commands, N m
  fig8_position_errors.png    position errors e_x, e_y of the true tip, mm
"""
from __future__ import annotations

import argparse
import contextlib
import json
import signal
import sys
import threading
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from scara_smc.names import CONTROLLER_LOOP, PLANT_LOOP
from scara_smc.params import build, parameters
from scara_smc.params.node_parameters import PlantNodeParameters
from scara_smc.sim import claims
from scara_smc.tools.bag_analysis import (
    BagError,
    ExperimentRecord,
    assumed_parameters,
    read_record,
    record_metrics,
    record_parameters,
    task_forces,
    tip_positions,
    tracking_error_max,
)
from scara_smc.tools.cli import add_parameter_arguments
from scara_smc.tools.files import (
    pyplot,
    replaced_atomically,
    save_figure_atomically,
    write_text_atomically,
)

FIGURES = {
    'fig4_path.png': 'Fig. 4: reference and actual path',
    'fig5_velocity_references.png': 'Fig. 5: velocity references',
    'fig6_control_forces.png': 'Fig. 6: control forces',
    'fig7_joint_torques.png': 'Fig. 7: joint torques',
    'fig8_position_errors.png': 'Fig. 8: position errors',
}


def warm_up() -> threading.Thread:
    """Import matplotlib (Agg) in a thread of its own and return it: a caller with time to
    wait (``experiment``, while its nodes stop and the bag closes) does not wait for the
    import afterwards (0.8 s here). The import releases the interpreter every few ms, so
    the caller's other threads (the recorder's) keep taking messages meanwhile."""
    thread = threading.Thread(target=pyplot, name='report-warm-up', daemon=True)
    thread.start()
    return thread


def _axes(title: str, xlabel: str, ylabel: str):
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.0), dpi=110)
    ax.set_title(title)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    return fig, ax


def _time_plot(path: Path, title: str, t, series: dict[str, np.ndarray], ylabel: str) -> None:
    fig, ax = _axes(title, 'time [s]', ylabel)
    for label, values in series.items():
        ax.plot(t, values, label=label, linewidth=0.9)
    ax.legend()
    fig.tight_layout()
    save_figure_atomically(fig, path)
    plt = pyplot()
    plt.close(fig)


def write_path_figure(record: ExperimentRecord, values: dict, out: Path) -> Path:
    """The paper's Fig. 4 (the reference and the true tip's path) as a PNG file in ``out``."""
    plt = pyplot()
    tip = tip_positions(record, values)
    fig, ax = _axes(FIGURES['fig4_path.png'], 'x [mm]', 'y [mm]')
    ax.plot(record.x_desired[:, 0] * 1e3, record.x_desired[:, 1] * 1e3, label='reference',
            linewidth=2.5, alpha=0.5)
    ax.plot(tip[:, 0] * 1e3, tip[:, 1] * 1e3, label='actual (true tip)', linewidth=0.9)
    ax.set_aspect('equal', adjustable='datalim')
    ax.legend()
    fig.tight_layout()
    save_figure_atomically(fig, out / 'fig4_path.png')
    plt.close(fig)
    return out / 'fig4_path.png'


def write_time_figures(record: ExperimentRecord, values: dict, out: Path) -> list[Path]:
    """The paper's Figs. 5-8 (velocity references, control forces, joint torques, position
    errors against time) as PNG files in ``out``."""
    t = record.t
    error = record.x_desired - tip_positions(record, values)
    force = task_forces(record, values)
    plots = {
        'fig5_velocity_references.png': (
            {'x': record.v_desired[:, 0], 'y': record.v_desired[:, 1]}, 'velocity [m/s]'),
        'fig6_control_forces.png': ({'Fx': force[:, 0], 'Fy': force[:, 1]}, 'force [N]'),
        'fig7_joint_torques.png': (
            {'base (joint 1)': record.torque[:, 0], 'elbow (joint 2)': record.torque[:, 1]},
            'torque [N m]'),
        'fig8_position_errors.png': (
            {'e_x': error[:, 0] * 1e3, 'e_y': error[:, 1] * 1e3}, 'error [mm]'),
    }
    for name, (series, ylabel) in plots.items():
        _time_plot(out / name, FIGURES[name], t, series, ylabel)
    return [out / name for name in plots]


class FiguresBeside:
    """write_time_figures in a child process forked from this one, while this one draws the
    animation and Fig. 4: the two halves of the report on two CPUs. The child starts from this
    process's memory (the record read, matplotlib imported), so it costs no start-up. It
    ignores SIGINT (a Ctrl-C at the terminal is this process's to handle), ends its files
    cleanly on SIGTERM (``close``) and leaves by os._exit, so that nothing this process
    holds (a DDS participant in ``experiment``) is torn down twice; a child that outlives an
    interrupt of this process is ended at its exit (a daemon). ``result()`` returns the
    figures' paths, or raises what the child raised (an OSError of a full disk)."""

    def __init__(self, record: ExperimentRecord, values: dict, out: Path) -> None:
        import multiprocessing
        pyplot()  # imported (or its import finished) before the fork
        sys.stdout.flush()
        sys.stderr.flush()
        context = multiprocessing.get_context('fork')
        self._answers, answer = context.Pipe(duplex=False)
        # no signal between the fork and the child's own handlers
        held = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
        try:
            self._process = context.Process(target=_figures_in_child, daemon=True,
                                            args=(record, values, out, answer))
            self._process.start()
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, held)
        answer.close()

    def result(self) -> list[Path]:
        try:
            kind, value = self._answers.recv()
        except EOFError:  # the child died without a word
            self._process.join()
            raise RuntimeError(f'drawing the figures failed (exit {self._process.exitcode})'
                               ) from None
        self._process.join()
        if kind == 'error':
            raise value
        return [Path(path) for path in value]

    def close(self) -> None:
        if self._process.is_alive():
            self._process.terminate()
            self._process.join(timeout=5.0)
            if self._process.is_alive():
                self._process.kill()
        self._process.join()
        self._answers.close()

    def __enter__(self) -> FiguresBeside:
        return self

    def __exit__(self, *exc_info) -> None:
        self.close()


def _figures_in_child(record: ExperimentRecord, values: dict, out: Path, answer) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(1))  # the partial files are removed
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT, signal.SIGTERM})
    try:
        answer.send(('figures', [str(path)
                                 for path in write_time_figures(record, values, out)]))
    except Exception as error:  # noqa: BLE001 (raised in the parent, by result())
        answer.send(('error', error))


ANIMATION = 'animation.gif'


def write_animation(record: ExperimentRecord, values: dict, path: Path, speed: float = 1.0,
                    fps: float = 12.0, max_frames: int = 300) -> int:
    """An animated GIF of the run: the arm at its true (else measured) angles over the
    desired path with the tip's trace, and the tip error against time. ``speed``: 1 is real
    time, 0.5 half as fast; at most ``max_frames`` frames (longer runs skip more samples).
    Returns the number of frames.

    The still parts (axes, desired path, error curve) are drawn once; each frame restores
    that background and draws only the moving artists (the arm, the trace, the time cursor
    and label) before Pillow takes the pixels, so a frame costs a few milliseconds."""
    plt = pyplot()
    from PIL import Image

    from scara_smc.core.description import link_points
    arm = build.arm_parameters(values['plant'])
    q = record.q_true if record.q_true is not None and not np.isnan(record.q_true).any() \
        else record.q_measured
    tip = tip_positions(record, values)
    error_mm = np.linalg.norm(record.x_desired - tip, axis=1) * 1e3
    t = record.t
    # simulated time per frame: speed / fps
    step = max(1, round(speed / (fps * max(float(np.median(np.diff(t))), 1e-9))))
    frames = list(range(0, len(t), step))[:max_frames]
    fig, (ax_arm, ax_err) = plt.subplots(1, 2, figsize=(9.0, 4.0), dpi=80,
                                         gridspec_kw={'width_ratios': [1.1, 1.0]})
    reach = arm.link1_length + arm.link2_length
    ax_arm.set(xlim=(-reach, reach), ylim=(-0.15 * reach, reach), aspect='equal',
               xlabel='x [m]', ylabel='y [m]', title='arm (base_link)')
    ax_arm.plot(record.x_desired[:, 0], record.x_desired[:, 1], color='0.6', linewidth=2.0,
                label='desired path')
    trace, = ax_arm.plot([], [], color='tab:orange', linewidth=1.0, label='tip', animated=True)
    links, = ax_arm.plot([], [], 'o-', color='tab:blue', linewidth=4.0, markersize=6,
                         animated=True)
    ax_arm.legend(loc='lower right', fontsize=8)
    ax_err.plot(t, error_mm, color='tab:red', linewidth=0.9)
    ax_err.set(xlabel='time [s]', ylabel='|e| [mm]', title='tip error')
    ax_err.grid(True, alpha=0.3)
    cursor = ax_err.axvline(t[0], color='k', linewidth=0.8, animated=True)
    label = ax_arm.text(0.02, 0.95, '', transform=ax_arm.transAxes, fontsize=9, animated=True)
    fig.tight_layout()
    canvas = fig.canvas
    canvas.draw()  # the still parts, once
    background = canvas.copy_from_bbox(fig.bbox)
    images = []
    for i in frames:
        points = np.array(link_points(arm, q[i]))
        links.set_data(points[:, 0], points[:, 1])
        trace.set_data(tip[:i + 1, 0], tip[:i + 1, 1])
        cursor.set_xdata([t[i], t[i]])
        label.set_text(f't = {t[i]:.3f} s  ({speed:g}x)')
        canvas.restore_region(background)
        for artist in (trace, links, cursor, label):
            fig.draw_artist(artist)
        images.append(Image.frombuffer('RGBA', canvas.get_width_height(),
                                       bytes(canvas.buffer_rgba()), 'raw', 'RGBA', 0, 1)
                      .convert('RGB'))
    plt.close(fig)
    # one palette for every frame (the first one's colours plus the moving artists'),
    # so that the frames quantise fast and the colours do not flicker
    palette = images[-1].quantize(colors=64, method=Image.Quantize.MEDIANCUT)
    frames_p = [image.quantize(palette=palette, dither=Image.Dither.NONE) for image in images]
    with replaced_atomically(path, 'wb') as stream:
        frames_p[0].save(stream, format='GIF', save_all=True, append_images=frames_p[1:],
                         duration=round(1000 / fps), loop=0, optimize=False)
    return len(frames)


def summary_lines(m: dict[str, Any]) -> list[str]:
    """A few lines of the metrics, in mm, N and N m."""
    tracking, cruise = m['tracking_error_m'], m['tracking_error_cruise_m']
    return [
        f"tracking error |e|: RMS {tracking['rms'] * 1e3:.3f} mm, max {tracking['max'] * 1e3:.3f}"
        f" mm; cruise RMS {cruise['rms'] * 1e3:.3f} mm, max {cruise['max'] * 1e3:.3f} mm",
        'peak |F|: {:.1f}, {:.1f} N   peak |tau|: {:.2f}, {:.2f} N m'.format(
            *m['peak_abs_force_N'], *m['peak_abs_torque_Nm']),
        'chattering: torque total variation {:.0f}, {:.0f} N m/s; power above {:g} Hz '
        '{:.1%}, {:.1%}'.format(*m['torque_total_variation_Nm_per_s'],
                                m['high_frequency_cutoff_Hz'],
                                *m['torque_power_share_above_cutoff']),
        'beside the encoder\'s ringing: p99 |tau| {:.2f}, {:.2f} N m; smoothed torque '
        'variation {:.0f}, {:.0f} N m/s'.format(*m['p99_abs_torque_Nm'],
                                               *m['torque_smoothed_variation_Nm_per_s']),
    ]


def bag_loop_failures(record, values) -> list[str]:
    """loop_criteria.* against the plant's last status in the bag and the tracking error
    measured from the bag's setpoints and joint states (tracking_error_max)."""
    from scara_smc.rt.loop_verdict import LoopCriteria, loop_failures, reported_runaways
    runaway = reported_runaways({PLANT_LOOP: record.plant_loop,
                                 CONTROLLER_LOOP: record.controller_loop})
    # a bag of an older run may predate loop_criteria: the package's values then
    plant = {**parameters.graph_values()['plant'], **values['plant']}
    return loop_failures(LoopCriteria.of(plant),
                         PlantNodeParameters.from_values(plant).time_mode == 'real_time',
                         record.plant_loop, tracking_error_max(record, values), runaway)


def run_name(bag: Path) -> str:
    """The run's name: its folder's for a bag in the experiment's layout (RUN/bag), else
    the bag folder's own."""
    return bag.resolve().parent.name if bag.name == 'bag' else bag.name


def write_report(bag: Path, out: Path, files=(), overrides=None,
                 extra: dict[str, Any] | None = None, animation: bool = True,
                 animation_speed: float = 1.0,
                 references: claims.ReferenceJob | None = None,
                 record: ExperimentRecord | None = None) -> dict[str, Any]:
    """Figures, the animation (unless ``animation`` is false), metrics.json and report.md for
    ``bag`` in ``out``; returns the metrics (with the time each part took). ``record``: the
    bag already read (experiment reads it once, for its verdict). ``references``:
    the claims' reference simulations already started for the run's values (as
    ``experiment`` does when the loop ends); started here, beside the figures, otherwise or
    when the bag's values are not the ones it was started for."""
    import time
    out.mkdir(parents=True, exist_ok=True)
    began = started = time.perf_counter()
    record = read_record(bag) if record is None else record
    values = record_parameters(record, files, overrides)
    try:
        result = record_metrics(record, values).as_dict()
    except ValueError as error:  # too few answered samples for any figure
        raise BagError(f'{bag}: {error}') from None
    result['samples'] = int(len(record.t))
    result['message_counts'] = record.counts
    result['problems'] = record.problems
    result['assumed_parameters'] = assumed_parameters(record)
    result.update(extra or {})
    result['loop_failures'] = (result['run'].get('loop_failures', [])
                               if 'run' in result else bag_loop_failures(record, values))
    # complete: nothing missing or changed and a loop that held
    result['complete'] = not record.problems and not result['loop_failures']
    timing = {'read_and_metrics_s': time.perf_counter() - started}
    result['report_timing'] = timing
    with contextlib.ExitStack() as stack:
        if references is None or not references.answers(values):
            references = stack.enter_context(claims.ReferenceJob(values))
        # the small result first: a disk that fills with the figures leaves the metrics
        write_text_atomically(out / 'metrics.json', json.dumps(result, indent=2) + '\n')
        started = time.perf_counter()
        beside = stack.enter_context(FiguresBeside(record, values, out))
        frames = 0
        if animation:
            frames = write_animation(record, values, out / ANIMATION, animation_speed)
            timing['animation_s'] = time.perf_counter() - started
        figures = [write_path_figure(record, values, out), *beside.result()]
        timing['figures_s'] = time.perf_counter() - started  # beside the animation
        started = time.perf_counter()
        try:
            verdicts = claims.judge(result, values, simulated=references.result())
            claims_failure = ''
        except RuntimeError as error:  # (a law that fails in the references: one line)
            verdicts, claims_failure = [], str(error)
        timing['claims_wait_s'] = time.perf_counter() - started
    timing['total_s'] = time.perf_counter() - began  # (the figures overlap the animation)
    result['claims'] = [verdict.as_dict() for verdict in verdicts]
    result['claims_failure'] = claims_failure  # '' when judged
    write_text_atomically(out / 'metrics.json', json.dumps(result, indent=2) + '\n')
    lines = [f'# Experiment report: {run_name(bag)}', '']
    if result['loop_failures']:
        lines += ['**The loop failed**: ' + '; '.join(result['loop_failures']), '']
    lines += [
             f'Bag: `{bag}` ({result["samples"]} samples, '
             f'{record.t[-1]:.3f} s). Metrics: `metrics.json`.', '']
    if record.problems:
        lines += ['**Not a clean run**: the metrics below describe what was recorded, not the '
                  'experiment as configured.', '']
        lines += [f'- {problem}' for problem in record.problems] + ['']
    lines += [f'- {line}' for line in summary_lines(result)]
    claims_lines = (claims.table_lines(verdicts) if not claims_failure else
                    [f'**Not judged**: {claims_failure}'])
    lines += ['', "## The paper's claims", '', *claims_lines, '',
              'The references (sign_smc, the perturbed plants) are simulations with this '
              "run's parameters; the bounds are the package's reading of the paper's words "
              '(scara_smc/sim/claims.py).']
    lines += ['', '## Figures', '']
    if frames:
        lines += [f'![The run, animated ({animation_speed:g}x real time, {frames} frames)]'
                  f'({ANIMATION})', '']
    for figure in figures:
        lines += [f'![{FIGURES[figure.name]}]({figure.name})', '']
    loop = (f"the loop {result['run']['wall_time_s']:.2f} s; "
            if 'wall_time_s' in result.get('run', {}) else '')
    lines += [f'Timing: {loop}report: ' + ', '.join(
        f"{k.removesuffix('_s').replace('_', ' ')} {v:.2f} s" for k, v in timing.items()), '']
    lines += ['## Messages per topic', '', '| topic | messages |', '|---|---|']
    lines += [f'| `{topic}` | {count} |' for topic, count in sorted(record.counts.items())]
    lines += ['', '## Parameters', '',
              'As used by each node' + ('' if record.parameters else
                                        ' (not stored in the bag: given or default values)')
              + ':', '', '```yaml', yaml.safe_dump(values, sort_keys=True).rstrip(), '```', '']
    write_text_atomically(out / 'report.md', '\n'.join(lines))
    return result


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
