"""Durable analysis jobs: rows in the database are the truth; queues only deliver work."""
