"""Closed-loop report of one recording: metrics table, route map, indicators, contact sheet."""
