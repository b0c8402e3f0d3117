"""``python -m granwave``: the command line."""

from granwave.present.cli import main

main()
