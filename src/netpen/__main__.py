"""``python -m netpen``: the same as the ``netpen`` command."""

from netpen._entry import main

main()
