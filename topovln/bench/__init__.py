"""Benchmarks: ``topovln bench env|maps|controller|planner`` print one JSON object each.

Speed targets live here, never in timed tests. Every figure of one report comes from one run,
so ratios between them are meaningful on a noisy machine.
"""
