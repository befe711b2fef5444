"""Validation: the case registry (registry.py), shared helpers (common.py), fluid cases
(fluid.py), body cases (bodies.py), the sweep behind --all (sweep.py), the stress suite
(stress.py) and the reference tables (reference/)."""
