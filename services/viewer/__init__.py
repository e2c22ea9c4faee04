"""Viewer service: the run, live, in the browser and in Foxglove."""
