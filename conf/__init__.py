"""Hydra configs shipped as package data (found through ``pkg://parce_bench.conf``)."""
