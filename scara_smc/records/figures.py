"""The paper's Figs. 4-8 and the animation of a run, drawn from an ExperimentRecord.

Figures (PNG), in the paper's order:
  fig4_path.png                  reference and actual tip path in the x-y plane, mm
  fig5_velocity_references.png   x and y velocity references, m/s
  fig6_control_forces.png        task-space forces Fx, Fy, N
  fig7_joint_torques.png         base and elbow torque commands, N m
  fig8_position_errors.png       position errors e_x, e_y of the true tip, mm
"""
from __future__ import annotations

import signal
import sys
import threading
from pathlib import Path

import numpy as np

from scara_smc.params import build
from scara_smc.params.node_parameters import typed
from scara_smc.records.bag_analysis import (
    ExperimentRecord,
    task_forces,
    tip_positions,
)
from scara_smc.records.files import (
    pyplot,
    replaced_atomically,
    save_figure_atomically,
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
    arm = build.arm_parameters(typed('plant', values['plant']).arm)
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

