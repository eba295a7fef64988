"""The contracts: message types, Zenoh key expressions and every component's declared interface."""
