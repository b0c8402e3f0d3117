"""``python -m granwave.cli``: the command line."""

from granwave.cli import main

main()
