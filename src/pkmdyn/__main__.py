"""``python -m pkmdyn ...``: the same as the ``pkmdyn`` command."""

from .cli import main

main()
