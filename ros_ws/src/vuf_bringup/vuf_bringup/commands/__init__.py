"""Verb groups of the `vuf` command line; each module has register(parser)."""
