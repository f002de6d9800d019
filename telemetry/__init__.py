"""Telemetry: pacing, transports and recording of simulated samples."""
