"""The ``omnijump`` command line."""
