"""Scene -> run: body mass properties and states (bodies.py), the rotor wrench (rotor.py), the
in-process body link (link.py), particles and the prepared solver run (run.py), the in-process
driver with its summary (inprocess.py), the progress line (progress.py), provenance."""
