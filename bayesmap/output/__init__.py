"""Stage 6, output: summaries, figures and the HTML report of a run."""
