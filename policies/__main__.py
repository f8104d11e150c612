"""``python -m policies``: the ``safeshield`` command (``policies.jobs.cli.main``)."""

import sys

from policies.jobs.cli import main

if __name__ == "__main__":
    sys.exit(main())
