"""Demonstrations, table schemas, atomic writes, results paths, seeds, and the experts."""
