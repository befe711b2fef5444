"""Run logs (MCAP): reading (read.py), replay, info, plot and export."""
