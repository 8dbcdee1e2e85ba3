"""`python -m topovln ...`: the `topovln` command (what torchrun launches with `-m topovln`)."""

from topovln.cli import main

raise SystemExit(main())
