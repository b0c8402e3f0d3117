"""The core layer: errors, units, validation, workers and the shipped examples.

It imports nothing else of granwave (docs/architecture.md).
"""
