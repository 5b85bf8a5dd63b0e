"""``python -m cagegrasp``: the same as the ``cagegrasp`` command (:mod:`cagegrasp.cli`)."""

import sys

from cagegrasp.cli.app import main

sys.exit(main())
