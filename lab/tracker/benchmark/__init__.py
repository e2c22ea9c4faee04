"""Helpers of ``python -m lab.tracker.bench``: OTB loading, metrics, trackers, report."""
