"""The `burnout` command-line tool: thin subcommands over sim, telemetry and replay."""
