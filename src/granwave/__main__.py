"""``python -m granwave``: the command line."""

from granwave.cli import main

main()
