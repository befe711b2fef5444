"""numba's on-disk cache, renewed as a whole when a source of the compiled packages changes.

numba checks a cached function against its own file only (its documented limit: "changes in
symbols defined in another file are not recognised"). The pair loops inline the pair terms,
kernels, neighbour helpers and the schedule from other files, so after a change there (a git
pull, an edit) they would go on running the old machine code: seen in this checkout as 46
fluid velocities one ulp off after 150 steps, from a cache older than an edit elsewhere. So
each cache directory of the packages keeps a digest of their sources beside numba's files;
where it differs, every cached function there is dropped and compiles afresh, once (the
default scene: ~25 s more on its first run).

The cache directories are where numba puts them (numba/core/caching.py): `__pycache__` beside
the sources, or under NUMBA_CACHE_DIR when that is set, or under the user's cache directory
(~/.cache/numba) for a checkout it cannot write. Not covered: a process started before the
sources changed and still running (it compiles what it loaded, into the renewed cache): restart
long runs after a pull. A read-only install is rewritten file by file when pip upgrades it."""
import hashlib
import os
from pathlib import Path

STAMP = "ditch-sources.sha256"


def sources_digest(dirs) -> str:
    """sha256 of the name and bytes of every .py file directly in each directory, in order."""
    h = hashlib.sha256()
    for d in dirs:
        for f in sorted(Path(d).glob("*.py")):
            h.update(f.name.encode())
            h.update(b"\0")
            h.update(f.read_bytes())
            h.update(b"\0")
    return h.hexdigest()


def _subpath(source_dir: Path) -> str:
    """numba's name for a source directory inside a cache root (get_suitable_cache_subpath)."""
    d = os.path.abspath(source_dir)
    return f"{os.path.basename(d)}_{hashlib.sha1(d.encode()).hexdigest()}"


def cache_dirs(source_dir):
    """(directory, create it if missing) for each place numba may keep this directory's cache."""
    source_dir = Path(source_dir)
    out = [(source_dir / "__pycache__", True)]
    if os.environ.get("NUMBA_CACHE_DIR"):
        out.append((Path(os.environ["NUMBA_CACHE_DIR"]) / _subpath(source_dir), True))
    try:
        user = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "numba"
    except RuntimeError:  # no home directory to be found
        return out
    out.append((user / _subpath(source_dir), False))  # only if numba made it
    return out


def refresh(dirs) -> bool:
    """For every cache directory of the given source directories: when the digest of all their
    sources is not the one recorded there (none recorded: caches from before this check), drop
    numba's files (.nbi index, .nbc code) and record the digest, once every drop succeeded.
    Returns whether any file was dropped. A directory it cannot write is left as it is. Two
    processes doing it at once is safe: numba reads a missing cache file as a miss."""
    dirs = [Path(d) for d in dirs]
    try:
        digest = sources_digest(dirs)
    except OSError:
        return False
    dropped = False
    for d in dirs:
        for cache, create in cache_dirs(d):
            stamp = cache / STAMP
            try:
                if stamp.read_text().strip() == digest:
                    continue
            except OSError:
                pass  # none yet, or unreadable: renew
            if not cache.is_dir() and not create:
                continue
            clean = True
            for f in [*cache.glob("*.nbi"), *cache.glob("*.nbc")]:
                try:
                    f.unlink()
                    dropped = True
                except FileNotFoundError:
                    pass  # another process dropped it first
                except OSError:
                    clean = False
            if not clean:
                continue  # no digest: the next start tries again
            try:
                cache.mkdir(parents=True, exist_ok=True)
                tmp = cache / f"{STAMP}.{os.getpid()}.tmp"
                tmp.write_text(digest + "\n")
                os.replace(tmp, stamp)  # whole or not at all: a reader never sees half a digest
            except OSError:
                pass
    return dropped
