"""Replication of the seed report's results: `make replicate` runs :mod:`replication.run_all`."""
