"""What a run leaves and how it is read back: bags, their analysis, figures, reports and
the atomic writes they all use (shared by the experiment tool and the other tools)."""
