"""``python -m omnijump`` runs the command line."""

from omnijump.cli.main import main

main()
