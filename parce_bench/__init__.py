"""parce_bench: a benchmark library for competency-aware robot navigation."""

__version__ = "0.1.0"
