"""Control laws side by side, plant-side scenarios, and the comparison command."""
import csv
import subprocess
import sys
from dataclasses import fields

import numpy as np
import pytest
from graph_support import BIN

from scara_smc.core import arm as model
from scara_smc.params import build, definitions, parameters
from scara_smc.params.node_parameters import typed
from scara_smc.sim.simulate import experiment_metrics, simulate
from scara_smc.tools import compare


def run(**overrides):
    return simulate(parameters.graph_values(overrides=overrides))


@pytest.fixture(scope='module')
def by_law():
    return {law: run(control_law=law) for law in build.LAWS}


def test_every_law_is_a_choice_bounded_and_documented():
    assert definitions.definitions()['control_law'].choices == tuple(build.LAWS)
    for name, law in build.LAWS.items():
        rms, peak = law.tracking_bound
        assert 0 < rms < peak, name
        assert sys.modules[law.__module__].__doc__, f'{name}: its module states its equations'
        for gain in fields(law.Gains):
            assert definitions.definitions()[f'{name}.{gain.name}'].description


@pytest.mark.parametrize('law', list(build.LAWS))
def test_each_law_tracks_the_line_within_its_bound(by_law, law):
    m = experiment_metrics(by_law[law])
    rms, peak = build.LAWS[law].tracking_bound
    assert m.tracking.rms < rms and m.tracking.max < peak
    limits = by_law[law].parameters['plant']['torque_limits']
    assert np.all(np.abs(by_law[law].applied_torque) <= limits)


def test_sign_smc_chatters_far_more_than_the_papers_law_at_comparable_tracking(by_law):
    paper = experiment_metrics(by_law['chattering_free_smc'])
    sign = experiment_metrics(by_law['sign_smc'])
    boundary = experiment_metrics(by_law['boundary_layer_smc'])
    assert sign.tracking.rms <= paper.tracking.rms  # it tracks at least as well...
    for axis in (0, 1):  # ...at several times the torque variation
        assert sign.torque_variation_rate[axis] > 5 * paper.torque_variation_rate[axis]
        assert (paper.torque_variation_rate[axis] < boundary.torque_variation_rate[axis]
                < sign.torque_variation_rate[axis])
    assert min(sign.torque_high_frequency_share) > 0.9


def test_computed_torque_with_an_exact_model_linearises_the_arm():
    ideal = dict(control_law='computed_torque', coulomb_friction=[0.0, 0.0],
                 encoder_counts_per_revolution=1_000_000_000)
    exact = experiment_metrics(run(**ideal))
    wrong = experiment_metrics(run(**ideal, **{'computed_torque.model_inertia_scale': 0.5}))
    assert exact.tracking.max < 1e-4  # what remains: the held torque, x_d'' by difference
    assert wrong.tracking.max > 10 * exact.tracking.max


@pytest.mark.parametrize('q', [(0.3, 1.1), (-1.0, 2.4)])
def test_tip_payload_adds_a_point_mass_to_the_inertia(q):
    arm = build.arm_parameters(typed('plant', parameters.node_values('plant')).arm)
    mass = 1.5
    heavy = model.with_tip_payload(arm, mass)
    jac = np.array(model.jacobian(arm, q)).reshape(2, 2)
    added = np.array(model.mass_matrix(heavy, q)) - np.array(model.mass_matrix(arm, q))
    assert added.reshape(2, 2) == pytest.approx(mass * jac.T @ jac, rel=1e-12)


def test_a_scenario_changes_the_plant_and_not_the_controller():
    nominal = parameters.graph_values()
    heavy = parameters.graph_values(overrides={'payload_mass': 2.0, 'friction_scale': 1.5})
    assert heavy['controller'] == nominal['controller']
    assert heavy['trajectory'] == nominal['trajectory']
    plant, base = (build.plant_parameters(typed('plant', heavy['plant'])),
                   build.plant_parameters(typed('plant', nominal['plant'])))
    assert plant.arm.p1 > base.arm.p1
    assert plant.coulomb_friction[0] == 1.5 * base.coulomb_friction[0]
    law, base_law = build.law_of(heavy['controller']), build.law_of(nominal['controller'])
    assert law.model.nominal_inertia == base_law.model.nominal_inertia
    assert not np.array_equal(simulate(heavy).q, simulate(nominal).q)


def test_measurement_delay_reports_the_encoders_of_earlier_samples():
    delay = 3
    result = run(measurement_delay_samples=delay)
    enc = build.encoder(typed('plant', parameters.node_values('plant')))
    quantised = np.vectorize(enc.quantise)(result.q)
    assert np.array_equal(result.q_measured[delay:], quantised[:-delay])
    assert np.array_equal(result.q_measured[:delay], np.repeat(quantised[:1], delay, axis=0))


def test_step_tip_force_acts_from_its_start_only():
    nominal = run()
    start = 1.0
    pushed = run(tip_disturbance_force=[0.0, 30.0], tip_disturbance_profile='step',
                 tip_disturbance_start=start)
    before = nominal.t <= start
    assert np.array_equal(pushed.q[before], nominal.q[before])
    assert np.abs(pushed.error[~before, 1] - nominal.error[~before, 1]).max() > 1e-4


def test_every_configured_scenario_is_valid_and_changes_the_run():
    nominal = run()
    for name, overrides in compare.scenarios().items():
        if not overrides:
            continue
        result = simulate(parameters.graph_values(overrides=overrides))
        changed = (len(result.t) != len(nominal.t)) or not np.array_equal(result.q, nominal.q)
        assert changed, name


def test_compare_writes_table_csv_and_overlays(tmp_path):
    proc = subprocess.run([str(BIN / 'compare'), '--simulate', '--laws',
                           'chattering_free_smc,sign_smc', '--scenarios', 'nominal,friction_x2',
                           '-o', str(tmp_path)], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    rows = list(csv.DictReader(open(tmp_path / 'comparison.csv')))
    assert [(r['law'], r['scenario']) for r in rows] == [
        ('chattering_free_smc', 'nominal'), ('sign_smc', 'nominal'),
        ('chattering_free_smc', 'friction_x2'), ('sign_smc', 'friction_x2')]
    reference = experiment_metrics(run(control_law='sign_smc'))
    assert float(rows[1]['rms_error_mm']) == pytest.approx(reference.tracking.rms * 1e3)
    assert 'ROS-free simulator' in (tmp_path / 'comparison.md').read_text()
    for scenario in ('nominal', 'friction_x2'):
        assert (tmp_path / f'overlay_{scenario}.png').stat().st_size > 10_000


def test_compare_on_the_node_graph_gives_the_simulators_numbers(tmp_path):
    proc = subprocess.run([str(BIN / 'compare'), '--laws', 'boundary_layer_smc', '--scenarios',
                           'tip_force_step', '-o', str(tmp_path)], capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    row = next(csv.DictReader(open(tmp_path / 'comparison.csv')))
    reference = experiment_metrics(simulate(parameters.graph_values(overrides={
        **compare.scenarios()['tip_force_step'], 'control_law': 'boundary_layer_smc'})))
    assert float(row['rms_error_mm']) == pytest.approx(reference.tracking.rms * 1e3, rel=1e-9)
    assert 'node graph' in (tmp_path / 'comparison.md').read_text()


def test_unknown_law_is_refused(tmp_path):
    proc = subprocess.run([str(BIN / 'compare'), '--simulate', '--laws', 'pid', '-o',
                           str(tmp_path)], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2 and 'pid' in proc.stderr
