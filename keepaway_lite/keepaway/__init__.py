"""A pure-Python Keepaway (3v2, 4v3, 5v4, any N keepers vs M takers) on pymunk."""
from __future__ import annotations
