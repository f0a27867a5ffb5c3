"""Reports: plots (matplotlib, Agg backend) and text summaries. Writes files; no numerics."""
