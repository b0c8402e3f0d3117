"""The model layer: materials and their data, contact laws, yielding, the chain, the media, sensor
kinds and run options. Small immutable dataclasses; they know nothing of the solver.
"""
