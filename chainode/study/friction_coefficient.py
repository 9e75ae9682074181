"""Fig. 6 and 7: F_y = 4 N, mu = 0.1, 0.3, 0.5, 0.7."""

from ._series import run_series

DESCRIPTION = "Fig 6-7: F_y = 4 N, mu = 0.1..0.7: velocity maps and decay along the chain"


def run(ctx):
    """Run the study; returns its summary."""
    return run_series(ctx, "friction_coefficient",
                      "Friction coefficient series (paper Fig. 6 and 7)", (6, 7),
                      [(0.1, 4.0), (0.3, 4.0), (0.5, 4.0), (0.7, 4.0)],
                      lambda c: f"mu={c.mu:g}")
