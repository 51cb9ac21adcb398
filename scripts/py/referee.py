"""Check recorded fetches from their MCAP files alone and print what was measured.

    scripts/referee runs/<run>.mcap [more.mcap ...] [--details]

Per file: PASS or the number of problems (``--details`` lists them), the carried object's
least clearance, the fastest finger and arm joint against its URDF limit, the rotation's end
error and the recorder's receive lag. Exit status 0 if every file passes, 1 if one does not,
2 for a missing or unreadable file.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from pregrasp_referee.figures import recording_figures


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("recordings", nargs="+", type=Path, help="MCAP files of fetches")
    parser.add_argument("--details", action="store_true", help="list every problem found")
    args = parser.parse_args(argv)
    status = 0
    for path in args.recordings:
        try:
            figures = recording_figures(path)
        except (FileNotFoundError, ValueError) as err:
            print(f"{path}: {err}", file=sys.stderr)
            return 2
        print(figures.summary(), flush=True)
        if args.details:
            for problem in figures.problems:
                print(f"    {problem}")
        status = max(status, 1 if figures.problems else 0)
    return status


if __name__ == "__main__":
    sys.exit(main())
