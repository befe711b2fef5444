"""numba's cache renewed when a source changes in another file than the cached function's
(sph_engine/jit_cache.py): numba alone runs the old machine code; after refresh, the new."""
import subprocess
import sys
import textwrap

from sph_engine.jit_cache import STAMP, refresh, sources_digest

CALL = "import sys; sys.path.insert(0, {d!r}); {refresh}import a; print(a.f(1.0))"


def _package(tmp_path, g_body):
    """a.py (cached f, calling g) written once: numba before 0.62 would see a rewrite of it by
    its mtime; b.py (g) rewritten with each body."""
    pkg = tmp_path / "pkg"
    if not pkg.exists():
        pkg.mkdir()
        (pkg / "a.py").write_text(textwrap.dedent("""
            from numba import njit
            from b import g

            @njit(cache=True)
            def f(x):
                return g(x) + 1.0
            """))
    (pkg / "b.py").write_text(textwrap.dedent(f"""
        from numba import njit

        @njit
        def g(x):
            return {g_body}
        """))
    return pkg


def _run(pkg, with_refresh):
    code = CALL.format(d=str(pkg), refresh=(
        f"from sph_engine.jit_cache import refresh; refresh([{str(pkg)!r}]); "
        if with_refresh else ""))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    return float(out.stdout.split()[-1])


def test_a_change_in_an_inlined_file_reaches_the_cached_caller(tmp_path):
    pkg = _package(tmp_path, "2.0 * x")
    assert _run(pkg, with_refresh=False) == 3.0  # compiled and cached
    _package(tmp_path, "10.0 * x")  # b.py changes; a.py, the cached function's file, does not
    assert _run(pkg, with_refresh=False) == 3.0  # numba alone: the stale machine code
    assert _run(pkg, with_refresh=True) == 11.0  # renewed: the new g
    assert _run(pkg, with_refresh=True) == 11.0  # and cached again, the digest recorded


def test_refresh_drops_only_on_a_change_and_records_the_digest(tmp_path):
    pkg = tmp_path / "p"
    cache = pkg / "__pycache__"
    cache.mkdir(parents=True)
    (pkg / "m.py").write_text("x = 1\n")
    for name in ("m.f-1.py311.nbi", "m.f-1.py311.1.nbc", "m.cpython-311.pyc"):
        (cache / name).write_bytes(b"old")
    assert refresh([pkg])  # no digest recorded: caches from before are dropped
    assert sorted(p.name for p in cache.iterdir()) == sorted(["m.cpython-311.pyc", STAMP])
    assert (cache / STAMP).read_text().strip() == sources_digest([pkg])
    (cache / "m.f-1.py311.nbi").write_bytes(b"new")
    assert not refresh([pkg]) and (cache / "m.f-1.py311.nbi").exists()  # unchanged: kept
    (pkg / "m.py").write_text("x = 2\n")
    assert refresh([pkg]) and not (cache / "m.f-1.py311.nbi").exists()


def test_refresh_follows_numba_cache_dir(tmp_path, monkeypatch):
    """With NUMBA_CACHE_DIR numba keeps the files under it, in a directory named after the
    sources' directory (numba's get_suitable_cache_subpath): those are renewed too."""
    from numba.core.caching import _CacheLocator
    from sph_engine import jit_cache
    pkg = tmp_path / "q"
    pkg.mkdir()
    (pkg / "m.py").write_text("x = 1\n")
    root = tmp_path / "numba-cache"
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(root))
    elsewhere = root / _CacheLocator.get_suitable_cache_subpath(str(pkg / "m.py"))
    assert (elsewhere, True) in jit_cache.cache_dirs(pkg)
    elsewhere.mkdir(parents=True)
    (elsewhere / "m.f-1.py311.nbi").write_bytes(b"old")
    assert refresh([pkg]) and not (elsewhere / "m.f-1.py311.nbi").exists()
    assert (elsewhere / STAMP).read_text().strip() == sources_digest([pkg])
