"""Speed of the ROS-free core: control law and plant per step, simulate versus real time.

Run: .venv/bin/python bench/core_speed.py [--repeat N]
Targets: law <= 10 us/step, plant <= 50 us per 1 ms step, simulate >= 20x real time.
Each figure is the best of N repeats (the least disturbed by other load on the machine).
"""
from __future__ import annotations

import argparse
import platform
import time

from scara_smc.core import dynamics
from scara_smc.core.dynamics import ArmState
from scara_smc.params import build, parameters
from scara_smc.params.node_parameters import typed
from scara_smc.sim.simulate import simulate


def best_of(repeat: int, function, count: int) -> float:
    """Best time per call of ``function`` (called ``count`` times per repeat), seconds."""
    best = float('inf')
    for _ in range(repeat):
        started = time.perf_counter()
        for _ in range(count):
            function()
        best = min(best, (time.perf_counter() - started) / count)
    return best


def step_speeds(repeat: int, law_steps: int = 20000, plant_steps: int = 5000
                ) -> tuple[float, float]:
    """Best time per step of the control law and of the plant (sliding), s."""
    values = parameters.graph_values()
    law = build.controller_of(values['controller'])
    plant = build.plant_parameters(typed('plant', values['plant']))
    start = build.initial_state(typed('plant', values['plant']))
    moving = ArmState(start.q, (0.8, -0.6))
    setpoint, velocity = (-0.29, 0.31), (0.3, 0.05)
    period = values['plant']['period']
    law_s = best_of(repeat, lambda: law.update(start.q, (0.8, -0.6), setpoint, velocity),
                    law_steps)
    plant_s = best_of(repeat, lambda: dynamics.step(plant, moving, (10.0, 2.0), period),
                      plant_steps)
    return law_s, plant_s


def machine_speed() -> str:
    """This machine's speed now (best of 3): the control law and the plant per step, us;
    the line the other benchmarks print beside their figures."""
    law_s, plant_s = step_speeds(3, law_steps=5000, plant_steps=1000)
    return f'machine speed: law {law_s * 1e6:.1f} us, plant {plant_s * 1e6:.1f} us per step'


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--repeat', type=int, default=5)
    args = parser.parse_args()
    values = parameters.graph_values()
    law = build.controller_of(values['controller'])
    plant = build.plant_parameters(typed('plant', values['plant']))
    start = build.initial_state(typed('plant', values['plant']))
    period = values['plant']['period']

    law_s, plant_s = step_speeds(args.repeat)
    rest_s = best_of(args.repeat, lambda: dynamics.step(plant, start, (1.0, 0.5), period), 5000)
    duration = build.path(typed('trajectory', values['trajectory']).path).duration
    sim_s = best_of(args.repeat, lambda: simulate(values), 1)

    print(f'machine: {platform.processor() or platform.machine()}, '
          f'Python {platform.python_version()}')
    print(f'control law (chattering_free_smc): {law_s * 1e6:7.2f} us/step   (target <= 10)')
    print(f'plant, sliding, {plant.substeps} RK4 sub-steps:  {plant_s * 1e6:7.2f} us/step   '
          '(target <= 50)')
    print(f'plant, at rest (stick test):        {rest_s * 1e6:7.2f} us/step')
    print(f'simulate {duration:g} s experiment: {sim_s:.3f} s = {duration / sim_s:5.1f}x real time '
          '(target >= 20)')
    import numpy as np

    from scara_smc.sim.sweep import sweep
    runs = 1000
    gains = np.linspace(0.5, 2.0, runs)[:, None] * np.array(law.gains.update_gain)
    started = time.perf_counter()
    sweep(values, 'chattering_free_smc', {'update_gain': gains}, compiled=False)
    elapsed = time.perf_counter() - started
    print(f'sweep: {runs} runs of the {duration:g} s experiment in {elapsed:.1f} s = '
          f'{runs / elapsed:.0f} runs/s in numpy arrays (target: 1000 runs <= 60 s)')
    from scara_smc.sim import compiled
    if compiled.available():
        warm = compiled.warm_up()
        started = time.perf_counter()
        sweep(values, 'chattering_free_smc', {'update_gain': gains}, compiled=True)
        elapsed = time.perf_counter() - started
        print(f'sweep, compiled dynamics: {runs} runs in {elapsed:.1f} s = '
              f'{runs / elapsed:.0f} runs/s (compiled or loaded beforehand in {warm:.1f} s)')

if __name__ == '__main__':
    main()
