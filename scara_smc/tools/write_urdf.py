"""Print the URDF of the arm for the package defaults and any --params-file/--set given
(urdf/scara_smc.urdf is this output for the defaults)."""
from __future__ import annotations

import argparse
import sys

from scara_smc.params import build, errors, parameters
from scara_smc.params.arguments import add_parameter_arguments
from scara_smc.params.node_parameters import PlantNodeParameters


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='write_urdf', description=__doc__.split('\n')[0])
    add_parameter_arguments(parser)
    args = parser.parse_args(argv)
    try:
        values = parameters.node_values('plant', args.params_file, dict(args.overrides))
        sys.stdout.write(build.robot_description(PlantNodeParameters.from_values(values)))
    except errors.ParameterError as error:
        print(f'write_urdf: {error}', file=sys.stderr)
        return 2
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
