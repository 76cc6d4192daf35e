"""Built-in competency estimators (overall) and regional mappers, one module per method.

Each is declared under the entry-point groups ``parce_bench.estimators`` /
``parce_bench.mappers`` in pyproject.toml — the same mechanism third-party plugins use.
"""
