"""Post-processing: metrics (numpy only) and the paper's figures (matplotlib, Agg)."""
