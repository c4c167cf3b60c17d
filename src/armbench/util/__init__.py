"""The ground floor: errors, the numba wrapper, text helpers, atomic writes, plain JSON,
checking plain data against fields, and the plugin hook. Imports nothing of armbench
above it (tests/test_layers.py holds every folder to the layer rule)."""
