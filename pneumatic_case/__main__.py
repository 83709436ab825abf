"""``python -m pneumatic_case``: the whole case study, or one of the design studies.

``python -m pneumatic_case sizing ...`` and ``python -m pneumatic_case
robustness ...`` run :mod:`pneumatic_case.studies_cli`; anything else goes
to the main job, :func:`pneumatic_case.cli.main`.
"""

import sys


def _dispatch(argv):
    from .studies_cli import COMMANDS

    if argv and argv[0] in COMMANDS:
        from .studies_cli import main as studies_main

        return studies_main(argv)
    from .cli import main

    return main(argv)


if __name__ == "__main__":
    sys.exit(_dispatch(sys.argv[1:]))
