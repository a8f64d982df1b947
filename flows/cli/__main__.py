"""``python -m flows.cli``: the ``ccil`` command."""

from flows.cli import main

if __name__ == "__main__":
    raise SystemExit(main())
