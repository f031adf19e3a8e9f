"""``python -m gcs`` is ``rov gcs``."""

import argparse
import sys

from gcs.commands import add_arguments, run
from rovcore import UserError


def main(argv: list[str] | None = None) -> int:
    """Parse the arguments and run the ground station."""
    parser = argparse.ArgumentParser(prog="python -m gcs", description="The ROV ground station "
                                     "(the same as `rov gcs`; see `rov gcs --help`).")
    add_arguments(parser)
    args = parser.parse_args(argv)
    try:
        return run(args)
    except UserError as e:
        print(f"rov gcs: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
