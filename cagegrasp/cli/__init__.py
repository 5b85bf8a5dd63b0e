"""The ``cagegrasp`` command line: one package over the library (nothing below it imports it).

* :mod:`~cagegrasp.cli.app`: the parser, :func:`main` and the list of command groups.
* :mod:`~cagegrasp.cli.common`: exit codes, shared arguments, JSON/table output.
* :mod:`~cagegrasp.cli.core`: ``check``, ``check2d``, ``paper``, ``designs``.
* :mod:`~cagegrasp.cli.optimize`: ``optimize``, ``optimize2d``.
* :mod:`~cagegrasp.cli.studies`: ``plot``, ``sweep``, ``export-urdf``.
"""

from cagegrasp.cli.app import build_parser, main

__all__ = ["build_parser", "main"]
