"""CLI subcommands of the optimiser (``optimize``, ``optimize2d``): registered by cagegrasp.cli."""


def register(sub) -> None:
    """Add the optimiser's subcommands to the ``cagegrasp`` parser (filled in by issue 3)."""
