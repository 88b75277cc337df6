"""`simulate`: run the experiment in the ROS-free reference simulator and print its metrics."""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from scara_smc.core.laws import LawFailure
from scara_smc.params import errors, parameters
from scara_smc.params.arguments import add_parameter_arguments
from scara_smc.records.files import write_text_atomically
from scara_smc.sim.simulate import experiment_metrics, simulate


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog='simulate', description='Run the paper experiment without ROS (the reference the '
        'node graph reproduces) and print tracking, effort and chattering metrics.')
    add_parameter_arguments(parser)
    parser.add_argument('--json', metavar='FILE', help='also write the metrics to FILE')
    args = parser.parse_args(argv)
    try:
        values = parameters.graph_values(args.params_file, dict(args.overrides))
    except (errors.ParameterError, FileNotFoundError) as error:
        print(f'simulate: {error}', file=sys.stderr)
        return 2
    started = time.perf_counter()
    try:
        result = simulate(values)
    except LawFailure as error:
        print(f'simulate: {error}', file=sys.stderr)
        return 1
    elapsed = time.perf_counter() - started
    metrics = experiment_metrics(result).as_dict()
    duration = float(result.t[-1])
    metrics['simulated_duration_s'] = duration
    metrics['real_time_factor'] = duration / elapsed
    tracking, cruise = metrics['tracking_error_m'], metrics['tracking_error_cruise_m']
    print(f'simulated {duration:.3f} s ({len(result.t)} samples) in {elapsed:.3f} s '
          f'({duration / elapsed:.1f}x real time)')
    print(f"tracking error |e|: RMS {tracking['rms'] * 1e3:.3f} mm, max "
          f"{tracking['max'] * 1e3:.3f} mm (cruise: RMS {cruise['rms'] * 1e3:.3f} mm, max "
          f"{cruise['max'] * 1e3:.3f} mm)")
    print('peak |F|: {:.1f}, {:.1f} N   peak |tau|: {:.2f}, {:.2f} N m'.format(
        *metrics['peak_abs_force_N'], *metrics['peak_abs_torque_Nm']))
    print('torque total variation: {:.0f}, {:.0f} N m/s   power above {:g} Hz: '
          '{:.1%}, {:.1%}'.format(*metrics['torque_total_variation_Nm_per_s'],
                                  metrics['high_frequency_cutoff_Hz'],
                                  *metrics['torque_power_share_above_cutoff']))
    if args.json:
        try:
            write_text_atomically(Path(args.json), json.dumps(metrics, indent=2))
        except OSError as error:  # WriteFailed: names the file; the metrics are printed
            print(f'simulate: {error}', file=sys.stderr)
            return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
