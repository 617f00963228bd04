"""The ``demo-rl`` command line: a thin typer app, one module per command group.

Command bodies parse their options and call one library function; heavy imports (torch, SB3, viser) are
deferred into the command bodies so that ``demo-rl --help`` stays fast.
"""
