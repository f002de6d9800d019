"""The rows of docs/paper-comparison.md, one module per topic (docs/paper_comparison.py
assembles and renders them): common (Row, runs, thresholds), cases, elastic,
instrumentation, two_body, trajectory, render."""
