"""Tipover Review service: storage, REST API, worker, accounts (adapts :mod:`core`)."""
