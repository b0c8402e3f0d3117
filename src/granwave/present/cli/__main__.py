"""``python -m granwave.present.cli``: the command line."""

from granwave.present.cli import main

main()
