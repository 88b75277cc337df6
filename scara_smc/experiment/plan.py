"""What a run is, decided before anything starts: the values (resolved, checked, as
the run's nodes get them), its parameter file, the launcher and recorder, its size."""
from __future__ import annotations

import functools
import os
import shutil
import subprocess
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from scara_smc import registry
from scara_smc.params import build, parameters
from scara_smc.params.node_parameters import PlantNodeParameters, typed
from scara_smc.rt import process_requests

# every node of the graph, one executable each (scara_smc.registry)
NODE_EXECUTABLES = registry.node_names()
RECORDER = 'recorder'  # its parameter section (scheduling of the recording threads)

COMPOSED_EXECUTABLE = 'composed'
OBSERVER_NAME = 'scara_smc_experiment'  # the node that records, in this process


class ExperimentError(RuntimeError):
    """The experiment could not run to completion; the text says why."""


def resolve(files, overrides, namespace: str = '') -> dict[str, dict[str, Any]]:
    """Every node's values and the recorder's in ``namespace`` ('/arm1', '' for the
    root), checked (including the builders' cross-parameter checks)."""
    values = parameters.graph_values(files, overrides, namespace)
    values[RECORDER] = parameters.node_values(RECORDER, files, overrides, namespace)
    process_requests.check_graph(values)
    return values


def as_run(values: dict[str, dict[str, Any]], namespace: str = '') -> dict[str, dict[str, Any]]:
    """The values the nodes of an experiment run with: every node waits unconfigured for the
    experiment, which drives its lifecycle (autostart false); the plant does nothing after
    the last sample; every node waits for the experiment's recorder (in the run's
    ``namespace``, '/arm1', or at the root)."""
    run = {node: dict(node_values) for node, node_values in values.items()}
    run['plant'].update(after_run='idle')
    for node in NODE_EXECUTABLES:
        run[node].update(autostart=False, required_subscriber=f'{namespace}/{OBSERVER_NAME}')
    return run


def write_parameter_file(values: dict[str, dict[str, Any]], path: Path,
                         namespace: str = '') -> Path:
    """A ROS parameter file with each node's complete values (``as_run``), each section
    named after the node's fully qualified name in ``namespace`` ('/arm1/plant'), as rcl
    matches them ('plant' is /plant only)."""
    body = {}
    for node, node_values in values.items():
        tree: dict[str, Any] = {}
        for name, value in node_values.items():
            parts = name.split('.')
            branch = tree
            for part in parts[:-1]:
                branch = branch.setdefault(part, {})
            branch[parts[-1]] = value
        body[f'{namespace}/{node}' if namespace else node] = {'ros__parameters': tree}
    path.write_text('# every value each node of this run used (written by experiment)\n'
                    + yaml.safe_dump(body, sort_keys=False))
    return path


def ros2_available() -> bool:
    """True when ros2cli is installed and knows this package (a sourced colcon install)."""
    if shutil.which('ros2') is None:
        return False
    probe = subprocess.run(['ros2', 'pkg', 'prefix', 'scara_smc'], capture_output=True,
                           timeout=60)
    return probe.returncode == 0


def ros2_bag_problem() -> str | None:
    """Why ``ros2 bag record -s mcap`` cannot record here (None when it can): ros2cli
    without rosbag2 (a ros-core install) has no ``bag`` verb, and rosbag2 without
    rosbag2_storage_mcap has no mcap storage."""
    try:
        probe = subprocess.run(['ros2', 'bag', 'record', '--help'], capture_output=True,
                               text=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired) as error:
        return f'ros2 bag record --help failed: {error}'
    if probe.returncode != 0:
        if "invalid choice: 'bag'" in probe.stderr:  # argparse's words, after ros2cli's metavar
            return 'no ros2 bag verb (rosbag2 is not installed: ros-jazzy-rosbag2)'
        last = (probe.stderr.strip().splitlines() or ['no output'])[-1]
        return f"no ros2 bag verb ({last.removeprefix('ros2: error: ')})"
    if 'mcap' not in probe.stdout:
        return 'ros2 bag has no mcap storage plugin (install rosbag2_storage_mcap)'
    return None


def choose_recorder(choice: str, use_ros2: bool) -> tuple[bool, str]:
    """(use ros2 bag, what to say): ``auto`` takes ros2 bag when ros2 runs the nodes and
    ros2 bag can record MCAP, else the built-in recorder."""
    if choice == 'builtin' or (choice == 'auto' and not use_ros2):
        return False, 'built-in recorder'
    problem = ros2_bag_problem()
    if problem is None:
        return True, 'ros2 bag record -s mcap'
    if choice == 'ros2bag':
        raise ExperimentError(f'--recorder ros2bag: {problem}')
    return False, f'built-in recorder ({problem})'


@dataclass(frozen=True)
class RunPlan:
    """What a run is, decided before anything starts."""

    values: dict[str, dict[str, Any]]
    run_dir: Path
    samples: int
    streams: list
    lock_step: bool
    use_ros2: bool
    use_ros2_bag: bool
    recorder_text: str
    executables: tuple[str, ...]
    external: tuple[str, ...] = ()
    namespace: str = ''  # the graph's ('/arm1'), '' for the root

    @classmethod
    def of(cls, args, values: dict[str, dict[str, Any]], run_dir: Path) -> RunPlan:
        _, samples, streams = run_shape(values)
        use_ros2 = args.launcher == 'ros2' or (args.launcher == 'auto' and ros2_available())
        lock_step = PlantNodeParameters.from_values(values['plant']).time_mode == 'lock_step'
        # ros2 bag record --use-sim-time takes /clock; in a namespace the plant's is not that
        use_ros2_bag, recorder_text = choose_recorder(
            args.recorder, use_ros2 and not (args.namespace and lock_step))
        external = tuple(args.external)
        return cls(values, run_dir, samples, streams,
                   lock_step, use_ros2, use_ros2_bag,
                   recorder_text,
                   (COMPOSED_EXECUTABLE,) if args.composed else
                   tuple(n for n in NODE_EXECUTABLES if n not in external), external,
                   args.namespace)

    def node_name(self, node: str) -> str:
        """A graph node's fully qualified name in this run ('/arm1/plant')."""
        return f'{self.namespace}/{node}'

    @functools.cached_property
    def plant(self) -> PlantNodeParameters:
        """The plant's typed parameters in this run."""
        return PlantNodeParameters.from_values(self.values[registry.PLANT])

    @property
    def time_mode(self) -> str:
        return self.plant.time_mode

    @property
    def period(self) -> float:
        """The servo period T, s."""
        return self.plant.period

    @property
    def answering_nodes(self) -> list[str]:
        """The graph's nodes other than the plant, which answer it (the trajectory, the
        controller and any registered node), by name in the registry's order."""
        return [node for node in NODE_EXECUTABLES if node != registry.PLANT]

    @property
    def spinning_before_start(self) -> list[str]:
        """The nodes this run starts that must spin before the plant's ~/start: in real
        time the answering nodes, whose first periods come with the plant's first sample
        (observer.start_experiment); none in lock-step, where the plant waits for each
        command."""
        if self.lock_step:
            return []
        return [self.node_name(node) for node in self.answering_nodes
                if node not in self.external]

    @property
    def bag_path(self) -> Path:
        return self.run_dir / 'bag'

    @property
    def logs(self) -> Path:
        return self.run_dir / 'logs'


def discovery_settings() -> str:
    """The discovery environment this run uses, as it is printed."""
    return ', '.join(f'{name}={os.environ[name]}' for name in (
        'ROS_AUTOMATIC_DISCOVERY_RANGE', 'ROS_STATIC_PEERS', 'ROS_DOMAIN_ID')
        if os.environ.get(name))


# a bag above this size is announced before the run starts
LARGE_BAG_BYTES = 1 << 30


def run_shape(values: dict[str, dict[str, Any]]) -> tuple[float, int, list]:
    """The run's duration (s), its number of samples and the streams its bag holds."""
    from scara_smc.nodes.streams import recorded_streams
    plant = PlantNodeParameters.from_values(values['plant'])
    duration = build.path(typed('trajectory', values['trajectory']).path).duration
    streams = recorded_streams(plant.command_interface, plant.time_mode == 'lock_step',
                               build.evaluation_every(plant),
                               plant.clock_period_samples)
    return duration, build.sample_count(plant.period, duration) + 1, streams


def size_check(values: dict[str, dict[str, Any]], run_dir: Path, timeout: float
               ) -> tuple[str | None, str | None]:
    """Before a run: a reason to refuse it (the bag does not fit on the disk, a real-time run
    longer than ``timeout``), and a note for a large bag or a lock-step run that --timeout
    may end."""
    from scara_smc.experiment.bag import estimated_bag_bytes
    plant = PlantNodeParameters.from_values(values['plant'])
    duration, samples, streams = run_shape(values)
    size = estimated_bag_bytes(streams, samples, len(plant.joint_names))
    existing = next(p for p in (run_dir, *run_dir.parents) if p.exists())
    free = shutil.disk_usage(existing).free
    what = f'{duration:g} s of experiment ({samples} samples), a bag of about {size / 1e9:.2g} GB'
    if size > free:
        return f'{what}: more than the {free / 1e9:.2g} GB free in {existing}', None
    if plant.time_mode == 'real_time' and duration > timeout:
        return f'{what}, in real time: longer than --timeout {timeout:g} s', None
    notes = []
    if size > LARGE_BAG_BYTES:
        notes.append(f'{what} ({free / 1e9:.2g} GB free)')
    if plant.time_mode == 'lock_step' and duration > timeout / 2:
        notes.append(f'lock-step runs at about real time here: --timeout {timeout:g} s may end '
                     f'this {duration:g} s run first')
    return None, '; '.join(notes) or None

