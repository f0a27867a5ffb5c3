"""Reports: plots (matplotlib, Agg backend), text summaries and identified URDFs. Writes files."""
