"""Slow, obviously-correct NumPy references, written independently of the pidac package."""
