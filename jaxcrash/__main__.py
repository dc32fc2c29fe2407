"""``python -m jaxcrash``, the same as the ``jaxcrash`` command."""

from .app.cli import main

if __name__ == "__main__":
    raise SystemExit(main())
