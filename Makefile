# The two commands of the README. Both create .venv with only Python 3.11 and pip.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin

.PHONY: install run test test-slow test-nojit validate bench clean

$(BIN)/ditch: pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e '.[test]'
	@touch $@

install: $(BIN)/ditch

run: install
	$(BIN)/ditch run

test: install
	$(BIN)/python -m pytest -q

test-slow: install
	$(BIN)/python -m pytest -q -m slow

# The fast unit tests with numba's JIT off: every njit function runs as the Python it is
# written in (prange as range), so the source is checked on its own, not only as compiled.
# Left out: tests that step a tank for long (minutes in Python) and tests/test_compiled.py
# (it compares compiled code with its source; it skips itself here). About 100 s of CPU.
NOJIT_TESTS := tests/test_terms.py tests/test_kernels.py tests/test_particles.py \
	tests/test_neighbours.py tests/test_mdbc.py tests/test_bodies.py tests/test_rigid_body.py \
	tests/test_solver.py tests/test_diagnostics.py
NOJIT_DESELECT := \
	--deselect tests/test_mdbc.py::test_hydrostatic_pressure_rho0_g_h_with_mdbc_walls_within_the_gate \
	--deselect tests/test_bodies.py::test_free_fall_z0_minus_g_t2_over_2_of_a_body_above_the_water \
	--deselect tests/test_solver.py::test_hydrostatic_equilibrium_tank_stays_still_short \
	--deselect tests/test_solver.py::test_three_d_step_runs_keeps_every_particle_and_leaks_nothing

test-nojit: install
	NUMBA_DISABLE_JIT=1 $(BIN)/python -m pytest -q $(NOJIT_TESTS) $(NOJIT_DESELECT)

validate: install
	$(BIN)/ditch validate hydrostatic
	$(BIN)/ditch validate dam-break-2d

bench: install
	$(BIN)/python benchmarks/dam_break_3d.py

clean:
	rm -rf $(VENV) *.egg-info out
