"""``python -m cagegrasp.cli``: the same as the ``cagegrasp`` command."""

import sys

from cagegrasp.cli.app import main

sys.exit(main())
