"""``python -m arm3dof``: the same as the ``arm3dof`` command."""

from .cli import main

raise SystemExit(main())
