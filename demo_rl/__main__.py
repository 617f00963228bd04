"""``python -m demo_rl`` runs the CLI."""

from demo_rl.cli.app import run

run()
