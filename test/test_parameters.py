"""Parameter definitions and the default parameter file agree; bad values are named."""
import pytest
import yaml

from scara_smc import build, parameters


def test_every_value_of_the_default_file_is_defined_for_its_node():
    sections = parameters.read_parameter_file(
        parameters.share_path(parameters.DEFAULT_PARAMETER_FILE))
    defined = parameters.definitions()
    for section, values in sections.items():
        for name in values:
            assert name in defined, f'{section}: {name} has no definition'
            if section != '/**':
                assert section in defined[name].nodes, f'{name} is not declared by {section}'


def test_every_node_resolves_every_declared_parameter():
    values = parameters.graph_values()
    for node in parameters.NODE_NAMES:
        assert set(values[node]) == set(parameters.definitions_for(node))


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
    with pytest.raises(parameters.ParameterError) as error:
        parameters.graph_values(overrides=override)
    assert f"parameter '{name}'" in str(error.value)
    assert 'allowed:' in str(error.value)


@pytest.mark.parametrize('override, message', [
    ({'path.end': [0.6, 0.0]}, 'path.end'),
    ({'period': 0.0007}, 'whole number of periods'),
    ({'arm.p1': 0.2}, 'arm.p1'),
    ({'nominal_configuration': [0.0, 0.0]}, 'nominal_configuration'),
])
def test_inconsistent_values_are_refused_by_the_builders(override, message):
    values = parameters.graph_values(overrides=override)
    with pytest.raises(parameters.ParameterError, match=message):
        build.path(values['trajectory'])
        build.plant_parameters(values['plant'])
        build.control_law(values['controller'])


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


def test_readme_parameter_reference_is_current():
    from pathlib import Path

    from scara_smc.tools.parameter_table import table
    readme = (Path(__file__).resolve().parent.parent / 'README.md').read_text()
    block = readme.split('<!-- parameter-table:start -->\n')[1].split(
        '\n<!-- parameter-table:end -->')[0]
    assert block == table(), 'README is stale: python -m scara_smc.tools.parameter_table'
