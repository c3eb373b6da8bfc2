"""The ``arm3dof`` command with ``identify`` and ``excite`` wired in (the lead wires them
into :func:`arm3dof.cli.get_parser`; until then the tests add them)."""

from __future__ import annotations

import arm3dof.cli as cli
from arm3dof.cli import identify, robots


def main(argv, monkeypatch=None) -> int:
    original = robots.add_parsers

    def both(sub):
        original(sub)
        if "identify" not in sub.choices:
            identify.add_parser(sub)

    if monkeypatch is not None:
        monkeypatch.setattr(robots, "add_parsers", both)
        return cli.main(argv)
    robots.add_parsers = both
    try:
        return cli.main(argv)
    finally:
        robots.add_parsers = original
