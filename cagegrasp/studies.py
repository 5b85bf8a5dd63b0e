"""CLI subcommands of the design studies (``plot``, ``sweep``, ``export-urdf``)."""


def register(sub) -> None:
    """Add the design-study subcommands to the ``cagegrasp`` parser (filled in by issue 5)."""
