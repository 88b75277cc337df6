"""A node executable's command line as rcl reads it: the --ros-args (parameter files, -p,
remaps of the node's name and namespace), the node's values resolved from them, what they
set that the package does not apply (warnings), and --help."""
from __future__ import annotations

import sys
from typing import Any, Callable, Sequence

from scara_smc.names import CLOCK
from scara_smc.nodes.process_node import ProcessNode
from scara_smc.params import definitions, parameter_files, parameters
from scara_smc.params.errors import ParameterError

# rcl command-line flags that take a value (``--ros-args`` section)
_FLAGS_WITH_VALUE = {'-p', '--param', '-r', '--remap', '--params-file', '-e', '--enclave',
                     '--log-level', '--log-file-name', '--log-config-file'}


def _ros_arguments(argv: list[str]) -> list[str]:
    """The arguments inside ``--ros-args ... [--]`` sections."""
    inside, found = False, []
    for arg in argv:
        if arg == '--ros-args':
            inside = True
        elif arg == '--' and inside:
            inside = False
        elif inside:
            found.append(arg)
    return found


def user_arguments(argv: list[str]) -> list[str]:
    """The arguments outside ``--ros-args ... [--]`` sections (without the program's name)."""
    inside, found = False, []
    for arg in argv[1:]:
        if arg == '--ros-args':
            inside = True
        elif arg == '--' and inside:
            inside = False
        elif not inside:
            found.append(arg)
    return found


def usage(program: str, factories: Sequence[Callable[[], ProcessNode]]) -> str:
    """What ``--help`` prints: how to start ``program``, and each node's topics and services
    (its module's docstring)."""
    docs = []
    for factory in factories:
        module = sys.modules.get(getattr(factory, '__module__', ''))
        doc = (module.__doc__ or '').strip() if module else ''
        if doc and doc not in docs:
            docs.append(doc)
    return '\n'.join([
        f'usage: ros2 run scara_smc {program} [--ros-args [--params-file FILE] '
        '[-p NAME:=VALUE] [-r FROM:=TO] ...]',
        '',
        *('\n'.join(docs).splitlines()),
        '',
        'Parameters: config/parameter_definitions.yaml (ros2 param list, ros2 param describe).',
        'Lifecycle: the node starts unconfigured; with autostart (the default) it configures '
        'and activates itself as a lifecycle manager would; with autostart false, ros2 '
        'lifecycle set NODE configure | activate | deactivate | cleanup | shutdown drives it.',
        'Exit codes: 0 done (or stopped by SIGINT/SIGTERM or shutdown), 1 the run failed, 2 '
        'bad parameters or arguments, 130/143 a signal before the node was built.'])


def _remaps(args: list[str]) -> list[tuple[str, str]]:
    """The ``-r FROM:=TO`` rules of ROS arguments, as (FROM, TO)."""
    return [(target, replacement) for flag, value in zip(args, args[1:] + [''])
            if flag in ('-r', '--remap')
            for target, _, replacement in [value.rpartition(':=')]]


def _node_name_remaps(args: list[str], kind: str) -> tuple[str, str]:
    """The node's name and namespace (without slashes) after ``__node`` and ``__ns`` remaps
    (for every node, or prefixed with ``kind:``)."""
    name, namespace = kind, ''
    for target, replacement in _remaps(args):
        node_prefix, _, what = target.rpartition(':')
        if node_prefix in ('', kind) and what == '__node':
            name = replacement
        elif node_prefix in ('', kind) and what == '__ns':
            namespace = replacement.strip('/')
    return name, namespace


def _resolve_command_line(kind: str, argv: list[str]
                          ) -> tuple[dict[str, Any], dict[str, tuple[Any, Any, str]], list[str]]:
    """Values of ``kind`` as rclpy resolves ``argv``; the ``-p`` values that another entry
    overrides: name -> (the -p value, the value used, where it comes from); and warnings.

    The values come in rcl's order (parameters.ParameterEntries, as for the tools): a ``-p``
    after a file whose node section came first wins, and one before it loses (rclcpp ranks
    node sections above ``/**`` instead, ros2/rclcpp#953).

    A name the node does not know, in ``-p`` or in a section naming the node, is a
    ParameterError; under ``/**`` (which a file shared with other packages' nodes may
    use) a name that no node of this package knows is a warning, and so is a section whose
    name is a near miss of this node's."""
    args = _ros_arguments(argv)
    name, namespace = _node_name_remaps(args, kind)
    full_name = '/' + f'{namespace}/{name}'.strip('/')
    values = definitions.default_values(kind)
    declared = definitions.definitions_for(kind)
    known = set(declared) | set(parameters.ROS_PARAMETERS)

    def own_name(key: str) -> bool:
        return key in known or key.startswith(parameters.ROS_PARAMETER_PREFIXES)
    entries = parameters.ParameterEntries()
    cli, warnings = {}, []
    for flag, value in zip(args, args[1:] + ['']):
        if flag in ('-p', '--param'):
            key, sep, raw = value.partition(':=')
            if not sep:
                raise ParameterError(f"-p {value}: expected name:=value")
            if not own_name(key):
                raise ParameterError(parameters.unknown_name(key, f' (-p) for {kind}', kind))
            cli[key] = parameter_files.load_yaml(raw, f'-p {value}')
            entries.add('/**', {key: cli[key]}, '-p')
        elif flag == '--params-file':
            for section, body in entries.add_file(value).items():
                applies = parameters.section_names_node(section, full_name)
                if applies and section.rsplit('/', 1)[-1] in ('*', '**'):  # shared
                    warnings += [parameters.unknown_name(key, f" under '{section}' in {value}")
                                 + ': no node of scara_smc uses it'
                                 for key in body if not parameters.is_known(key)]
                elif applies:
                    for key in body:
                        if not own_name(key):
                            raise ParameterError(parameters.unknown_name(
                                key, f" in section '{section}' of {value}", kind))
                elif ((tail := section.rsplit('/', 1)[-1]) != name
                      and tail not in parameters.SECTION_NODES
                      and parameters.closest(tail, [name])):
                    warnings.append(f"section '{section}' of {value} does not name this node "
                                    f"('{full_name}'): is it a typo?")
    winner = entries.apply(full_name, values)  # name: (section, where) of the value used
    if 'use_sim_time' in values and 'time_mode' in values:
        warnings += _time_mode_conflict(values['time_mode'], values['use_sim_time'])
    result = {key: values[key] for key in declared if key in values}
    parameters.check_values(kind, result)
    shadowed = {key: (cli[key], values[key], f"section '{winner[key][0]}' of {winner[key][1]}")
                for key in cli if key in declared and winner[key][1] != '-p'
                and values[key] != cli[key]}
    return result, shadowed, warnings


def _time_mode_conflict(time_mode: str, use_sim_time: Any) -> list[str]:
    """The warning for a ``use_sim_time`` that time_mode overrides (ros_parameters.
    apply_time_mode sets it from time_mode), or none."""
    sim_time = time_mode == 'lock_step'
    if use_sim_time == sim_time:
        return []
    source = "the plant's /clock" if sim_time else 'the wall clock'
    return [f'use_sim_time:={str(use_sim_time).lower()} is not applied: time_mode {time_mode} '
            f'runs on {source} (use_sim_time {str(sim_time).lower()})']


def namespaced_clock(kind: str, argv: list[str]) -> list[str]:
    """``argv`` with ``-r /clock:=/NS/clock`` when ``-r __ns:=/NS`` puts the process's nodes
    in a namespace (and /clock is not remapped already): the plant's lock-step clock and
    every node's time source stay inside their graph, so that several arms, each in a
    namespace of its own, share a domain without driving each other's time."""
    args = _ros_arguments(argv)
    _, namespace = _node_name_remaps(args, kind)
    clock_remapped = any(target.rpartition(':')[2] in (CLOCK, CLOCK.lstrip('/'))
                         for target, _ in _remaps(args))
    if not namespace or clock_remapped:
        return list(argv)
    return [*argv, '--ros-args', '-r', f'{CLOCK}:=/{namespace}{CLOCK}']


def command_line_values(kind: str, argv: list[str]) -> dict[str, Any]:
    """Parameters of the node ``kind`` as rcl resolves them from ``argv``, checked.

    Package defaults (``/**`` and the ``kind`` section), then the entries of --params-file
    sections and ``-p`` values (``/**``) that name the node (``plant``, ``/plant``,
    ``/ns/plant``, ``/**/plant``; a ``__node`` or ``__ns`` remap renames it), in the order
    rclpy applies them (_resolve_command_line).
    """
    return _resolve_command_line(kind, argv)[0]


def command_line_warnings(kind: str, argv: list[str]) -> list[str]:
    """One line per ``-p`` value that another entry overrides (see _resolve_command_line),
    per unknown name under ``/**`` and per section that looks meant for this node."""
    try:
        _, shadowed, warnings = _resolve_command_line(kind, argv)
    except (ParameterError, FileNotFoundError):
        return []  # reported where the values are resolved
    return [f'-p {key}:={cli} is shadowed by {where}, which sets {used}: rclpy applies '
            'parameter sections in the order their names first appear on the command line '
            "(-p counts as '/**'); give -p after the file that first names this node's "
            'section, or change the value there' for key, (cli, used, where) in shadowed.items()
            ] + warnings
