"""Parameter definitions and the default parameter file agree; bad values are named."""
import pytest
import yaml
from graph_support import BIN, bounded_memory

from scara_smc.params import definitions, errors, parameter_files, parameters


def test_every_value_of_the_default_file_is_defined_for_its_node():
    sections = parameter_files.read_parameter_file(
        parameters.share_path(parameters.DEFAULT_PARAMETER_FILE))
    defined = definitions.definitions()
    for section, values in sections.items():
        for name in values:
            assert name in defined, f'{section}: {name} has no definition'
            if section != '/**':
                assert section in defined[name].nodes, f'{name} is not declared by {section}'


def test_the_parameter_file_is_the_definitions_defaults_and_current():
    from scara_smc.tools import parameter_file
    installed = parameters.share_path(parameters.DEFAULT_PARAMETER_FILE)
    assert installed.read_text() == parameter_file.text(), (
        'config/scara_smc.yaml is stale: python -m scara_smc.tools.parameter_file')
    sections = parameter_files.read_parameter_file(installed)
    for node in (*definitions.NODE_NAMES, 'recorder'):
        declared = definitions.definitions_for(node)
        from_file = {**sections['/**'], **sections.get(node, {})}
        assert {k: v for k, v in from_file.items() if k in declared} == \
            definitions.default_values(node), node
    # a node's own default: the trajectory's and the recorder's scheduling
    assert definitions.default_values('trajectory')['scheduling.priority'] < \
        definitions.default_values('plant')['scheduling.priority']
    assert sections['recorder']['scheduling.priority'] == \
        definitions.definitions()['scheduling.priority'].default_for('recorder')


def _definition(**entry):
    base = dict(name='demo', type='double', nodes=('plant',), description='A demo.',
                validation=(('gt<>', (0.0,)),))
    return definitions.ParameterDefinition(**{**base, **entry})


@pytest.mark.parametrize('entry, named', [
    ({'default_value': -1.0}, 'default -1.0: -1.0 is not > 0'),
    ({'default_value': 'fast'}, 'expected float'),
    ({'default_value': 1.0, 'node_defaults': {'plant': 0.0}}, 'default 0.0'),
    ({'default_value': 1.0, 'node_defaults': {'controller': 2.0}},
     'node_defaults names controller, which does not declare it'),
])
def test_a_definition_with_a_bad_default_is_refused_naming_it(entry, named):
    with pytest.raises(ValueError) as error:
        _definition(**entry)
    assert 'demo' in str(error.value) and named in str(error.value), str(error.value)
    assert _definition(default_value=1.0, node_defaults={'plant': 2.0}).default_for('plant') \
        == 2.0


@pytest.mark.parametrize('section, named', [
    ({'update_gian': {'default_value': [0.05, 0.065]}}, 'update_gian: not a gain of the law'),
    ({'update_gain': {'default_value': [0.05, 0.065], 'unit': 'm'}},
     'update_gain: give only default_value'),
    ({'update_gain': [0.05, 0.065]}, 'update_gain: give only default_value'),
])
def test_a_law_section_of_the_definitions_gives_only_values(section, named):
    from scara_smc.core.laws import laws
    from scara_smc.core.laws.gains import gain_definitions
    declared = gain_definitions('chattering_free_smc', laws()['chattering_free_smc'].Gains)
    with pytest.raises(ValueError) as error:
        definitions._law_values('chattering_free_smc', section, declared)
    assert f'chattering_free_smc.{named}' in str(error.value), str(error.value)


def test_every_gain_of_every_law_has_its_value_in_the_definitions():
    from scara_smc.core.laws import laws
    for law_name in laws():
        gains = {n: d for n, d in definitions.definitions().items()
                 if n.startswith(law_name + '.')}
        assert gains and all(d.default_value is not None for d in gains.values()), law_name


def test_every_node_resolves_every_declared_parameter():
    values = parameters.graph_values()
    for node in definitions.NODE_NAMES:
        assert set(values[node]) == set(definitions.definitions_for(node))


@pytest.mark.parametrize('override, name', [
    ({'period': 0.0}, 'period'),
    ({'period': 1}, 'period'),
    ({'period': float('nan')}, 'period'),
    ({'coulomb_friction': [3.0]}, 'coulomb_friction'),
    ({'torque_limits': [245.0, -1.0]}, 'torque_limits'),
    ({'encoder_counts_per_revolution': 0}, 'encoder_counts_per_revolution'),
    ({'time_mode': 'sometimes'}, 'time_mode'),
    ({'chattering_free_smc.update_gain': [0.05, 0.0]}, 'chattering_free_smc.update_gain'),
    ({'joint_names': ['only_one']}, 'joint_names'),
    ({'elbow_sign': 0}, 'elbow_sign'),
])
def test_bad_values_are_refused_naming_the_parameter_and_the_rule(override, name):
    with pytest.raises(errors.ParameterError) as error:
        parameters.graph_values(overrides=override)
    assert f"parameter '{name}'" in str(error.value)
    assert 'allowed:' in str(error.value)


@pytest.mark.parametrize('override, message', [
    ({'path.end': [0.6, 0.0]}, 'path.end'),
    ({'period': 0.0007}, 'whole number of periods'),
    ({'arm.p1': 0.2}, 'arm.p1'),
    ({'nominal_configuration': [0.0, 0.0]}, 'nominal_configuration'),
])
def test_inconsistent_values_are_refused_by_the_rules(override, message):
    with pytest.raises(errors.ParameterError, match=message):
        parameters.graph_values(overrides=override)


def test_node_specific_override_reaches_only_that_node(tmp_path):
    values = parameters.graph_values(overrides={'controller:arm.p1': 3.0})
    assert values['controller']['arm.p1'] == 3.0
    assert values['plant']['arm.p1'] == 3.1877


def test_later_parameter_files_win(tmp_path):
    extra = tmp_path / 'faster.yaml'
    extra.write_text(yaml.safe_dump({
        '/**': {'ros__parameters': {'path': {'cruise_duration': 0.5}}},
        'plant': {'ros__parameters': {'integration_substeps': 8}}}))
    values = parameters.graph_values([extra])
    assert values['trajectory']['path.cruise_duration'] == 0.5
    assert values['plant']['integration_substeps'] == 8


REPEATED_SECTIONS = """\
/**:
  ros__parameters:
    period: 0.002
    scheduling:
      priority: 50
controller:
  ros__parameters:
    frame_id: world
/**:
  ros__parameters:
    frame_id: map
    scheduling:
      policy: other
"**":
  ros__parameters:
    lookahead_samples: 70
"""

# what rclpy itself makes of a file: a node that takes every override it is given
RCLPY_OVERRIDES = """\
import json, sys, rclpy
from rclpy.node import Node
rclpy.init(args=['x', '--ros-args', '--params-file', sys.argv[1]])
node = Node('controller', automatically_declare_parameters_from_overrides=True)
print(json.dumps({name: node.get_parameter(name).value for name in node._parameters}))
rclpy.shutdown()
"""


def test_a_section_given_twice_is_merged_as_rcl_merges_it(tmp_path):
    """Two '/**' sections (and '**') and a namespace given twice: the values rclpy gives a
    node from the file are the values read here, none lost."""
    import json
    import subprocess
    import sys

    path = tmp_path / 'repeated.yaml'
    path.write_text(REPEATED_SECTIONS)
    sections = parameter_files.read_parameter_file(path)
    assert sections['/**'] == {'period': 0.002, 'scheduling.priority': 50,
                               'scheduling.policy': 'other', 'frame_id': 'map',
                               'lookahead_samples': 70}
    rclpy_values = json.loads(subprocess.run(
        [sys.executable, '-c', RCLPY_OVERRIDES, str(path)], capture_output=True, text=True,
        timeout=60, check=True).stdout)
    # rclpy applies the sections in the order their names first appear: /** then controller
    expected = {**sections['/**'], **sections['controller']}
    assert {name: rclpy_values[name] for name in expected} == expected


def test_a_value_given_twice_in_one_section_is_refused_naming_both_lines(tmp_path):
    """rcl would keep the later one silently; a file with both is refused in one line."""
    path = tmp_path / 'twice.yaml'
    path.write_text('/**:\n  ros__parameters:\n    lookahead_samples: 60\n    period: 0.001\n'
                    '    lookahead_samples: 70\n')
    with pytest.raises(errors.ParameterError) as refused:
        parameter_files.read_parameter_file(path)
    message = str(refused.value)
    assert "'lookahead_samples' is given twice" in message and 'lines 3 and 5' in message
    assert str(path) in message and '\n' not in message


WILDCARD_SECTIONS = """\
/controller:
  ros__parameters:
    state_timeout_periods: 61
    diagnostics_period: 0.5
/**:
  ros__parameters:
    state_timeout_periods: 62
/**/controller:
  ros__parameters:
    diagnostics_period: 0.7
/arm1/*:
  ros__parameters:
    graph_check_period: 0.3
/*:
  ros__parameters:
    graph_check_period: 0.2
arm1/controller:
  ros__parameters:
    state_timeout_periods: 63
"""
RCLPY_IN_NAMESPACE = RCLPY_OVERRIDES.replace(
    "Node('controller', ", "Node('controller', namespace=sys.argv[2], ")


@pytest.mark.parametrize('namespace', ['/', '/arm1'])
def test_wildcard_sections_apply_in_file_order_as_rcl_applies_them(tmp_path, namespace):
    """'*' (one name), '**' (any number, none included), a section without its leading
    '/', a later section winning over an earlier one whatever its kind: the tools
    (node_values) and the node's resolver (command_line_values) give what rclpy gives."""
    import json
    import subprocess
    import sys

    from scara_smc.nodes.command_line import command_line_values
    path = tmp_path / 'wildcards.yaml'
    path.write_text(WILDCARD_SECTIONS)
    rclpy_values = json.loads(subprocess.run(
        [sys.executable, '-c', RCLPY_IN_NAMESPACE, str(path), namespace],
        capture_output=True, text=True, timeout=60, check=True).stdout)
    names = ['state_timeout_periods', 'diagnostics_period', 'graph_check_period']
    expected = {name: rclpy_values[name] for name in names}
    assert expected == ({'state_timeout_periods': 62, 'diagnostics_period': 0.7,
                         'graph_check_period': 0.2} if namespace == '/' else
                        {'state_timeout_periods': 63, 'diagnostics_period': 0.7,
                         'graph_check_period': 0.3})  # (what rclpy 7.1 does)
    tools = parameters.node_values('controller', [path], namespace=namespace.rstrip('/'))
    node = command_line_values('controller', ['controller', '--ros-args', '--params-file',
                                              str(path), '-r', f'__ns:={namespace}'])
    assert {name: tools[name] for name in names} == expected
    assert {name: node[name] for name in names} == expected


RCLPY_FILES = RCLPY_OVERRIDES.replace(
    "'--params-file', sys.argv[1]]", "'--params-file', sys.argv[1], '--params-file', sys.argv[2]]")


def test_two_files_apply_as_rcl_merges_their_sections(tmp_path):
    """A section name in a later file joins that name's entry, where it first appeared: the
    second file's /controller comes before the first file's /**, as in rclpy."""
    import json
    import subprocess
    import sys

    from scara_smc.nodes.command_line import command_line_values
    first, second = tmp_path / 'first.yaml', tmp_path / 'second.yaml'
    first.write_text('/controller:\n  ros__parameters:\n    state_timeout_periods: 7\n'
                     '/**:\n  ros__parameters:\n    state_timeout_periods: 8\n')
    second.write_text('/controller:\n  ros__parameters:\n    state_timeout_periods: 9\n')
    rclpy_values = json.loads(subprocess.run(
        [sys.executable, '-c', RCLPY_FILES, str(first), str(second)],
        capture_output=True, text=True, timeout=60, check=True).stdout)
    assert rclpy_values['state_timeout_periods'] == 8
    tools = parameters.node_values('controller', [first, second])
    node = command_line_values('controller', ['controller', '--ros-args', '--params-file',
                                              str(first), '--params-file', str(second)])
    assert tools['state_timeout_periods'] == node['state_timeout_periods'] == 8


def test_typed_parameter_classes_are_current_and_read_what_the_nodes_resolve():
    from scara_smc.params.node_parameters import PlantNodeParameters
    from scara_smc.tools import parameter_classes
    assert parameter_classes.TARGET.read_text() == parameter_classes.source(), (
        'scara_smc/params/node_parameters.py is stale: python -m scara_smc.tools.parameter_classes')
    values = parameters.node_values('plant', overrides={'plant:arm.p1': 3.5})
    params = PlantNodeParameters.from_values(values)
    assert params.arm.p1 == 3.5 and params.path.start == tuple(values['path.start'])
    assert params.loop_criteria.max_missed_periods == values['loop_criteria.max_missed_periods']


def test_the_parameter_reference_page_is_current():
    from scara_smc.tools.parameter_table import PAGE, page
    assert PAGE.read_text() == page(), \
        'docs/parameters.md is stale: python -m scara_smc.tools.parameter_table'


def test_parameter_files_are_typed_as_rcl_types_them(tmp_path):
    path = tmp_path / 'p.yaml'
    path.write_text('/**:\n  ros__parameters:\n    period: 1e-3\n    frame_id: "1e-3"\n'
                    '    arm:\n      p1: 3.1877e0\n    payload_mass: 1.0e308\n')
    values = parameter_files.read_parameter_file(path)['/**']
    assert values['period'] == 0.001 and values['frame_id'] == '1e-3'
    assert values['arm.p1'] == 3.1877 and values['payload_mass'] == 1.0e308
    with pytest.raises(errors.ParameterError, match="'payload_mass' = 1e\\+308"):
        parameters.node_values('plant', [path])  # a double, out of its range, not a string


TYPOS = {
    'name': ('controller:\n  ros__parameters:\n    chattering_free_smc:\n'
             '      update_gian: [0.1, 0.1]\n',
             "'chattering_free_smc.update_gian'", 'chattering_free_smc.update_gain'),
    'section': ('contoller:\n  ros__parameters:\n    control_law: sign_smc\n',
                "'contoller'", 'controller'),
    'syntax': ('/**:\n  ros__parameters:\n    period: [0.001\n', 'not valid YAML', 'line'),
    'binary': (b'\x00\xff\xfe\x00', 'not a text file', ''),
    'top level': ('- 1\n- 2\n', 'not a parameter file', 'list'),
    'alias': ('/**:\n  ros__parameters:\n    joint_names: &x [*x]\n', 'YAML aliases', 'line 3'),
    # short inputs that used to exhaust a process: an alias bomb, a 5000-digit integer, deep
    # nesting, a 300 kB string (its message is cut), more than the size limit
    'alias bomb': ('/**:\n  ros__parameters:\n    a: &a [x, x, x, x, x, x, x, x, x]\n'
                   '    b: &b [*a, *a, *a, *a, *a, *a, *a, *a, *a]\n', 'YAML aliases', ''),
    'big integer': ('/**:\n  ros__parameters:\n    period: ' + '9' * 5000 + '\n',
                    'beyond 64 bits', 'line 3'),
    'deep': ('/**:\n  ros__parameters:\n    period: ' + '[' * 100 + ']' * 100 + '\n',
             'nested deeper than', ''),
    'long string': ("/**:\n  ros__parameters:\n    tip_disturbance_profile: '" + 'x' * 300_000
                    + "'\n",
                    "'tip_disturbance_profile'", 'characters)'),
    'too large': ('# ' + 'x' * (1 << 20) + '\n', 'a parameter file may have at most', ''),
}


@pytest.mark.parametrize('tool', ['experiment', 'simulate', 'sweep', 'compare'])
@pytest.mark.parametrize('case', sorted(TYPOS))
def test_tools_refuse_bad_files_in_one_line(tmp_path, tool, case):
    import subprocess
    text, named, hint = TYPOS[case]
    path = tmp_path / 'p.yaml'
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    proc = subprocess.run([str(BIN / tool), '--params-file', str(path)],
                          capture_output=True, text=True, timeout=60, cwd=tmp_path,
                          preexec_fn=bounded_memory)
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert proc.returncode == 2 and len(lines) == 1, proc.stderr[:2000]
    assert named in lines[0] and hint in lines[0] and 'Traceback' not in proc.stderr
    assert len(lines[0]) < 1000  # one readable line, whatever the input


@pytest.mark.parametrize('special', ['fifo', '/dev/zero'])
def test_a_file_that_is_not_a_regular_file_is_refused_without_reading_it(tmp_path, special):
    import os
    import subprocess
    path = tmp_path / 'fifo' if special == 'fifo' else special
    if special == 'fifo':
        os.mkfifo(path)  # opening it would block for ever, /dev/zero never ends
    proc = subprocess.run([str(BIN / 'simulate'), '--params-file', str(path)],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and proc.stderr.strip() == f'simulate: {path}: not a regular file'


def test_a_cpu_range_beyond_any_machine_is_refused_before_it_is_expanded():
    from scara_smc.rt.realtime import parse_cpu_list
    with pytest.raises(ValueError, match='CPU numbers go up to'):
        parse_cpu_list('0-99999999999')
    assert parse_cpu_list('0-1,3') == (0, 1, 3)


@pytest.mark.parametrize('argument, named, hint', [
    ('contoller:control_law=sign_smc', "'contoller'", 'controller'),
    ('chattering_free_smc.update_gian=[0.1,0.1]', 'update_gian', 'update_gain'),
    ('period=[0.001', 'not valid YAML', ''),
    # a node-qualified name that node does not declare would be dropped: refused
    ('trajectory:control_law=sign_smc', "trajectory does not declare 'control_law'",
     'belongs to controller'),
    ('plant:chattering_free_smc.update_gain=[9,9]', 'plant does not declare', 'controller'),
])
def test_a_bad_set_is_refused_in_one_line(tmp_path, argument, named, hint):
    import subprocess
    proc = subprocess.run([str(BIN / 'simulate'), '--set', argument],
                          capture_output=True, text=True, timeout=60, cwd=tmp_path)
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert proc.returncode == 2, proc.stderr
    assert named in lines[-1] and hint in lines[-1] and 'Traceback' not in proc.stderr


def test_an_unwritable_run_folder_is_one_line(tmp_path):
    import subprocess
    (tmp_path / 'file').write_text('')
    from scara_smc.nodes.ros_env import without_domain_id
    proc = subprocess.run([str(BIN / 'experiment'), '--runs-dir',
                           str(tmp_path / 'file' / 'runs'), '--quiet'],
                          capture_output=True, text=True, timeout=60, env=without_domain_id())
    assert proc.returncode == 2 and 'cannot write the run folder' in proc.stderr
    assert 'Traceback' not in proc.stderr


def test_every_rule_reads_defined_parameters_and_names_one_of_them():
    from scara_smc.params.rules import RULES
    known = definitions.definitions()
    for rule in RULES:
        assert rule.parameter in rule.reads, rule
        assert set(rule.reads) <= set(known), rule
        nodes = set.intersection(*(set(known[name].nodes) for name in rule.reads))
        assert nodes, f'{rule.check.__name__}: no node declares all of {rule.reads}'


def test_definitions_speak_generate_parameter_librarys_validators_only():
    with pytest.raises(ValueError, match="unknown validator 'greater_than'"):
        definitions.ParameterDefinition('x', 'double', ('plant',), 'x',
                                       validation=(('greater_than', (0.0,)),))
    definition = definitions.definitions()['period']
    assert definition.validation == (('gt<>', (0.0,)), ('lt_eq<>', (0.1,)))
    assert definition.range() == (0.0, 0.1) and definition.read_only
    assert not definitions.definitions()['chattering_free_smc.update_gain'].read_only


@pytest.mark.parametrize('name, value, named', [
    ('deadline_spin_margin', 0.0009, 'longer than 0.5 x period'),
    ('graph_check_period', 1e-6, 'below 0.01'),
    ('diagnostics_period', 1e-9, 'below 0.01'),
    ('hold_publish_period', 0.0, 'below 0.01'),
])
def test_timers_and_spins_that_would_keep_a_thread_busy_are_refused(name, value, named):
    with pytest.raises(errors.ParameterError, match=named) as error:
        parameters.graph_values(overrides={name: value})
    assert name in str(error.value)
