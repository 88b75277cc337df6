"""Nodes that run elsewhere (``--external``): waited for, their parameters compared
with the run's, the run control set, through their parameter services."""
from __future__ import annotations

from typing import Any, Callable

from scara_smc.experiment.plan import ExperimentError, RunPlan, discovery_settings
from scara_smc.experiment.recording import Recording
from scara_smc.params import definitions


class ParameterMismatch(ExperimentError):
    """An external node runs with other values than the run's (exit code 2)."""


def await_external(plan: RunPlan, recording: Recording, alive: Callable[[], None],
                   timeout: float) -> None:
    """Wait for the external nodes on the network, compare every parameter they declare
    that is not run control with the run's values through their parameter services
    (ParameterMismatch naming the differences), then set the run control this run needs:
    required_subscriber (this run's recorder) and autostart false (this run drives the
    lifecycle)."""
    from scara_smc.experiment.graph_calls import GraphTimeout, set_node_parameters, wait_until
    observer = recording.observer
    names = {plan.node_name(node) for node in plan.external}

    def present() -> set[str]:
        return {f"{ns.rstrip('/')}/{name}" for name, ns in
                observer.get_node_names_and_namespaces()} & names

    try:
        wait_until(lambda: present() == names, timeout,
                   lambda: f'external node(s) not on the network after {timeout:g} s: '
                   + ', '.join(sorted(names - present())) + f' ({discovery_settings()})',
                   alive=alive)
        for node in plan.external:
            declared = definitions.definitions_for(node)
            defining = {name: value for name, value in plan.values[node].items()
                        if not declared[name].run_control}
            differences = parameter_differences(observer, plan.node_name(node), defining,
                                                timeout, alive)
            if differences:
                raise ParameterMismatch(
                    f'external {node} does not run with the run\'s parameters: '
                    + '; '.join(differences) + f' (start it with --params-file '
                    f"{plan.run_dir / 'parameters.yaml'})")
            control = {'required_subscriber': plan.values[node]['required_subscriber'],
                       'autostart': False}
            refused = set_node_parameters(observer, plan.node_name(node), control, timeout,
                                          alive)
            if refused:
                raise ExperimentError(f'external {node} cannot join this run: '
                                      + '; '.join(refused) + ' (start it again, then this run)')
    except GraphTimeout as error:
        raise ExperimentError(str(error)) from None


def parameter_differences(observer, node: str, expected: dict[str, Any], timeout: float,
                          alive) -> list[str]:
    """'name = value where the run has value' for each parameter of ``node`` (through its
    ~/get_parameters service) that differs from ``expected``."""
    from scara_smc.experiment.graph_calls import node_parameters
    from scara_smc.nodes.ros_parameters import plain
    got = node_parameters(observer, node, list(expected), timeout, alive)
    return [f'{name} = {got.get(name)!r} where the run has {expected[name]!r}'
            for name in sorted(expected) if got.get(name) != plain(expected[name])]

