"""The components that a robot runs, one package each (GenoM-style modules)."""
