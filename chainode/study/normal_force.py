"""Fig. 4 and 5: mu = 0.3, F_y = 2, 4, 6, 8 N."""

from ._series import run_series

DESCRIPTION = "Fig 4-5: mu = 0.3, F_y = 2..8 N: velocity maps and decay along the chain"


def run(ctx):
    """Run the study; returns its summary."""
    return run_series(ctx, "normal_force", "Normal force series (paper Fig. 4 and 5)", (4, 5),
                      [(0.3, 2.0), (0.3, 4.0), (0.3, 6.0), (0.3, 8.0)],
                      lambda c: f"F_y={c.normal_force:g} N")
