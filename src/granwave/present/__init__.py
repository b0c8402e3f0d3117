"""The presentation layer: the command line and the explorer page (the plots they draw live in
:mod:`granwave.plotting`).
"""
