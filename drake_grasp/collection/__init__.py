"""Automated data collection (the paper's Section 5): controller, trials, sharded dataset."""
