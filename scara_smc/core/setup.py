"""The plant side of one run as core objects: what the plant node, the simulator and the
sweep all run (sim.closed_loop), built once from parameter values by
scara_smc.params.build.experiment_setup."""
from __future__ import annotations

from dataclasses import dataclass

from scara_smc.core.disturbance import DelayLine, TipDisturbance
from scara_smc.core.dynamics import ArmState, PlantParameters
from scara_smc.core.encoder import Encoder
from scara_smc.core.trajectory import StraightLinePath


def sample_time(k: int, period: float) -> float:
    """Time of sample k, s: k T."""
    return k * period



@dataclass(frozen=True)
class ExperimentSetup:
    """The plant side of one run, built once from parameter values (experiment_setup):
    what the plant node, the simulator and the sweep all run (closed_loop.PlantSide).

    plant: the physical arm. initial_state: at rest at the initial pose. encoder: of both
    joints. disturbance: the tip force over time. measurement_delay_samples: how late the
    readings are handed on. path: the setpoints. period: T, s. samples: N + 1 (k = 0..N).
    """

    plant: PlantParameters
    initial_state: ArmState
    encoder: Encoder
    disturbance: TipDisturbance
    measurement_delay_samples: int
    path: StraightLinePath
    period: float
    samples: int

    def delay_line(self) -> DelayLine:
        """A fresh delay line of the measurements."""
        return DelayLine(self.measurement_delay_samples)

    def sample_time(self, k: int) -> float:
        """Time of sample k, s."""
        return sample_time(k, self.period)
