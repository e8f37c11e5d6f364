"""``python -m firmware_tools`` is the ``firmware-tools`` command."""

from firmware_tools.cli import main

raise SystemExit(main())
