"""``python -m liftedilc`` runs the ``liftedilc`` command."""

from liftedilc.cli import main

if __name__ == "__main__":
    raise SystemExit(main())
