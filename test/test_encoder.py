"""Encoder quantisation and servo-card velocity."""
import math

import numpy as np
import pytest

from scara_smc.core.encoder import Encoder, JointEncoders


def test_quantum_is_two_pi_over_the_count():
    assert Encoder(153600).quantum == 2 * math.pi / 153600


@pytest.mark.parametrize('angle', np.linspace(-7.0, 7.0, 1001))
def test_quantising_is_idempotent_and_within_half_a_count(angle):
    enc = Encoder(153600)
    once = enc.quantise(angle)
    assert enc.quantise(once) == once
    assert abs(once - angle) <= enc.quantum / 2 * (1 + 1e-9)
    assert enc.angle(enc.counts(angle)) == once


def test_backward_difference_velocity_counts_over_the_period():
    enc = Encoder(4096)
    reader = JointEncoders(enc, 0.001, (0.0, 0.0))
    assert reader.read((0.0, 0.0))[1] == (0.0, 0.0)
    # move 3 counts on joint 1 and -2 counts on joint 2 within one period
    angles, velocity = reader.read((3 * enc.quantum, -2 * enc.quantum))
    assert angles == (3 * enc.quantum, -2 * enc.quantum)
    assert velocity == pytest.approx((3 * enc.quantum / 0.001, -2 * enc.quantum / 0.001))
    # a motion below one count reads zero velocity
    assert reader.read((3.4 * enc.quantum, -2.3 * enc.quantum))[1] == (0.0, 0.0)


def test_non_positive_count_is_refused():
    with pytest.raises(ValueError, match='counts per revolution'):
        Encoder(0)
