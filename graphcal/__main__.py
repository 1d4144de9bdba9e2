"""``python -m graphcal``: the graphcal command (see :mod:`graphcal.cli`)."""

from graphcal.cli import command

command()
