"""The services around the physics packages, by concern; imports flow one way:
scene -> assemble -> cosim -> logs / validation -> cli (tests/test_architecture.py checks it)."""
