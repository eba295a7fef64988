"""Binds component declarations (interfaces/) to Zenoh and rerun: ports, services, tasks, liveliness,
state; plus the launcher and the ``shared-attention`` command line."""
