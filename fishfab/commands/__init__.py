"""One module per `fishfab` subcommand; each defines register(subparsers). See fishfab.cli."""
