"""The `cdf` command line: the only layer that knows every subcommand."""
