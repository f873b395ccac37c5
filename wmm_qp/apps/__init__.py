"""The applications over the library: the ``wmm-qp`` command line (``cli``, one table of
its subcommands; each command in a module of its own), the campaign and the live session."""
