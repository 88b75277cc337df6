"""The paper's claims judged on a run (scara_smc.sim.claims), from simulated runs."""
import copy

import pytest

from scara_smc.params import parameters
from scara_smc.sim import claims
from scara_smc.sim.simulate import experiment_metrics, simulate


def _run(law: str | None = None):
    values = parameters.graph_values()
    if law:
        values['controller']['control_law'] = law
    return experiment_metrics(simulate(values)).as_dict(), values


def _holds(verdicts) -> dict[str, bool]:
    return {v.claim.split(':')[0]: v.holds for v in verdicts}


def test_the_papers_law_with_the_papers_gains_holds_every_claim():
    run, values = _run()
    assert _holds(claims.judge(run, values)) == {'smooth control': True, 'tracking': True,
                                                 'robustness': True}


def test_the_sign_function_law_is_not_smooth_against_itself_but_tracks():
    run, values = _run('sign_smc')
    verdicts = claims.judge(run, values)
    assert _holds(verdicts)['smooth control'] is False
    assert 'ratio 1.00' in verdicts[0].evidence
    assert _holds(verdicts)['tracking'] is True  # the switching law tracks; it chatters


def test_the_smoothed_variation_separates_the_laws_the_raw_peak_does_not_measure():
    smooth, _ = _run()
    switching, _ = _run('sign_smc')
    for joint in (0, 1):
        assert (switching['torque_smoothed_variation_Nm_per_s'][joint]
                > 5 * smooth['torque_smoothed_variation_Nm_per_s'][joint])
        assert smooth['p99_abs_torque_Nm'][joint] <= smooth['peak_abs_torque_Nm'][joint]


@pytest.mark.parametrize('section, bound, claim', [
    ('tracking', 'max_error', 'tracking'),
    ('robustness', 'max_error', 'robustness'),
    ('smooth_control', 'max_variation_ratio', 'smooth control'),
])
def test_a_bound_tighter_than_the_run_fails_its_claim_only(section, bound, claim):
    run, values = _run()
    limits = copy.deepcopy(claims.bounds())
    limits[section][bound] = 1e-6
    holds = _holds(claims.judge(run, values, limits))
    assert holds.pop(claim) is False and all(holds.values())


def test_the_reference_job_in_its_own_process_gives_the_in_process_references():
    values = parameters.graph_values()
    values['plant']['friction_scale'] = 0.5
    with claims.ReferenceJob(values) as job:
        assert job.answers(values)
        other = copy.deepcopy(values)
        other['controller']['control_law'] = 'sign_smc'
        assert not job.answers(other)
        assert job.result() == claims.references(values)  # floats survive JSON exactly


def test_a_failed_reference_job_says_why():
    values = parameters.graph_values()
    values['controller']['control_law'] = 'no_such_law'
    with claims.ReferenceJob(values) as job, pytest.raises(RuntimeError) as failure:
        job.result()
    assert str(failure.value).startswith('the reference simulations failed: ')
    assert 'no_such_law' in str(failure.value)  # the process's last words


def test_a_closed_reference_job_leaves_no_process():
    job = claims.ReferenceJob(parameters.graph_values())
    job.close()
    assert job._process.poll() is not None
