"""A component's configuration error: a bad file, a missing marker, an argument that cannot work.

Raised from ``setup``; ``runtime.run`` prints it as one line and exits with ``EXIT_CONFIG`` (2), and
the launcher does not restart a component that exits so: a restart would fail the same way.
"""

from __future__ import annotations

EXIT_CONFIG = 2


class ConfigError(ValueError):
    """Says what is wrong and where (the file, the option)."""
