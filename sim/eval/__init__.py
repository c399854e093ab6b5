"""Evaluation suites: generated scene suites for the recognition figures."""
