"""The JSON keys docs/cli.md promises for ``daac eval --json`` and the bench results,
spelt out here (not imported from daac) so that the tests pin the contract rather than
the implementation."""

DESIGN_SUMMARY = frozenset(
    {
        "episodes",
        "success_rate",
        "collision_rate",
        "timeout_rate",
        "spl",
        "mean_path_length",
        "mean_steps",
    }
)
DESIGN_EPISODE = frozenset(
    {"scenario", "index", "outcome", "goals_reached", "steps", "path_length", "spl"}
)
