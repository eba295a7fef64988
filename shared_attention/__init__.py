"""The ``shared-attention`` command line: the one place that knows every other package."""
