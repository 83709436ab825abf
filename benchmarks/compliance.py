"""Compliance under a 20 N external force step, against K_d: the position loop alone and the compliance law.

    PYTHONPATH=. python benchmarks/compliance.py [--duration 3]

Prints :func:`pneumatic_case.studies.compliance.compliance_study` (the nominal plant: stick-slip friction, noise,
valve lag and delay) and the wall time.
"""

import argparse
import sys
import time


def main(argv=None):
    """Run the study and print it; return the exit status."""
    parser = argparse.ArgumentParser(prog="compliance", description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=3.0, help="seconds per run (default 3)")
    args = parser.parse_args(argv)
    from pneumatic_case.studies.compliance import compliance_lines, compliance_study

    start = time.perf_counter()
    rows = compliance_study(duration=args.duration)
    print("\n".join(compliance_lines(rows)))
    print(f"{len(rows)} runs in {time.perf_counter() - start:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
