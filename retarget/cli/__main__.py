"""`python -m retarget.cli`."""

from retarget.cli import main

main()
