"""Flight logs: the MCAP writer, salvage of crashed logs, summaries, readers and reports."""
