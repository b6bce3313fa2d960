"""``python -m analysis`` runs :func:`analysis.cli.main` (the same as ``lvca analyze``)."""
import sys

from .cli import main

sys.exit(main())
