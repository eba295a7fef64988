"""Every benchmark of the project, and the one timing helper they share (bench/timing.py).

``shared-attention bench NAME`` runs one (bench/cli.py). Benchmarks may import anything; nothing
imports them but the command line and their tests.
"""
