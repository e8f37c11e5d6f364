"""``python -m firmware_tools`` is the ``firmware-tools`` command."""

try:
    from firmware_tools.cli import main
except KeyboardInterrupt:  # Ctrl-C before main() handles it: quiet, as an interrupted command
    raise SystemExit(130) from None

raise SystemExit(main())
