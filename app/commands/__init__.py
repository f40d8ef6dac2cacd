"""The subcommands of `eva`, one module per group; app/cli.py registers them all."""
