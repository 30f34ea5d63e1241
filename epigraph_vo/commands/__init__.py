"""Subcommands of `epigraph-vo`, one module each (see :mod:`epigraph_vo.cli`)."""
