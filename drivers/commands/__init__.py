"""Driver-side subcommands of the silvia CLI (emulator, scan)."""
