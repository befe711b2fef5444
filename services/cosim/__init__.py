"""The co-simulation: key expressions and QoS (keys.py), Zenoh sessions (transport.py), what every
service shares (participant.py), the process entry point (worker.py), the launcher, the recorder,
and the three stepping services (sph.py, body.py, rotor.py)."""
