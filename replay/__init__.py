"""Replay: read recorded traces, align them with simulation, compare and overlay."""
