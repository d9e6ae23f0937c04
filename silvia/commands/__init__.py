"""Subcommands of the silvia CLI, one module each."""
