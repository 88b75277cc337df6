"""The sweep's figures: the gain grid's cost plane with its Pareto front, and the robustness
study's spread of costs per law."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from scara_smc.records.files import (
    pyplot,
    save_figure_atomically,
)


def write_robustness_figure(path: Path, results, variations) -> None:
    """RMS error and torque variation per law over the plants, as box plots."""
    plt = pyplot()
    laws = list(results)
    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 4.4), dpi=110)
    left.boxplot([results[law].rms_error * 1e3 for law in laws], whis=(0, 100))
    left.set_ylabel('RMS tracking error [mm]')
    right.boxplot([results[law].torque_variation for law in laws], whis=(0, 100))
    right.set_ylabel('torque total variation [N m/s]')
    right.set_yscale('log')
    for ax in (left, right):
        ax.set_xticks(range(1, len(laws) + 1), laws, rotation=25, ha='right')
        ax.grid(True, axis='y', alpha=0.3)
    runs = len(results[laws[0]].rms_error)
    fig.suptitle(f'{runs} plants: ' + ', '.join(f'{v.name} {v.low:g}..{v.high:g}'
                                                 for v in variations)
                 + ' (whiskers: min and max)')
    fig.tight_layout()
    save_figure_atomically(fig, path)
    plt.close(fig)


def write_figure(path: Path, costs, front, finite, law: str) -> None:
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6.4, 4.6), dpi=110)
    ok = costs[finite]
    ax.scatter(ok[:, 1], ok[:, 0] * 1e3, s=6, alpha=0.4, label='grid')
    order = np.argsort(costs[front][:, 1])
    ax.plot(costs[front][order, 1], costs[front][order, 0] * 1e3, 'o-', color='C3',
            markersize=3, label='Pareto front')
    ax.plot(costs[0, 1], costs[0, 0] * 1e3, '*', color='k', markersize=12,
            label='configured gains' + (' (paper)' if law == 'chattering_free_smc' else ''))
    ax.set_xscale('log')
    ax.set_yscale('log')
    ax.set_xlabel('torque total variation, both joints [N m/s]  (chattering)')
    ax.set_ylabel('RMS tracking error [mm]')
    ax.set_title(f'{law}: tracking against chattering')
    ax.grid(True, which='both', alpha=0.3)
    ax.legend()
    fig.tight_layout()
    save_figure_atomically(fig, path)
    plt.close(fig)
