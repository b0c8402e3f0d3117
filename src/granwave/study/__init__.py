"""The study layer: sweeps, the paper's studies and the inverse problem (fits), built on the solver
and the analysis below them.
"""
