"""``python -m plugdem.cli …``: the ``plugdem`` command."""

from plugdem.cli import main

main()
