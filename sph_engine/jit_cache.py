"""numba's on-disk cache, renewed as a whole when a source of the compiled packages changes.

numba checks a cached function against its own file only (its documented limit: "changes in
symbols defined in another file are not recognised"). The pair loops inline the pair terms,
kernels, neighbour helpers and the schedule from other files, so after a change there (a git
pull, an edit) they would go on running the old machine code: seen in this checkout as 46
fluid velocities one ulp off after 150 steps, from a cache older than an edit elsewhere. So
the packages keep a digest of their sources beside numba's cache files; when it differs,
every cached function of them is dropped and compiles afresh, once (a minute or two).

Only numba's in-tree cache (`__pycache__` beside the sources, where a checkout or an editable
install keeps it) is renewed: a read-only install is rewritten file by file when pip upgrades
it, which numba's own check sees."""
import hashlib
import os
from pathlib import Path

STAMP = "ditch-sources.sha256"  # in the first directory's __pycache__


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


def refresh(dirs) -> bool:
    """Drop numba's cache files (.nbi index, .nbc code) from every directory's __pycache__
    when the digest of the directories' sources is not the one recorded there (none recorded:
    caches from before this check, dropped too); record the new one. Returns whether any file
    was dropped. Nothing to write (a read-only install): nothing done. Two processes doing it
    at once is safe: numba reads a missing cache file as a miss."""
    dirs = [Path(d) for d in dirs]
    try:
        digest = sources_digest(dirs)
    except OSError:
        return False
    caches = [d / "__pycache__" for d in dirs]
    stamp = caches[0] / STAMP
    try:
        if stamp.read_text().strip() == digest:
            return False
    except OSError:
        pass  # none yet, or unreadable: renew
    dropped = False
    for c in caches:
        for f in [*c.glob("*.nbi"), *c.glob("*.nbc")]:
            try:
                f.unlink()
                dropped = True
            except OSError:
                pass
    try:
        caches[0].mkdir(exist_ok=True)
        tmp = stamp.with_name(f"{STAMP}.{os.getpid()}.tmp")
        tmp.write_text(digest + "\n")
        os.replace(tmp, stamp)  # whole or not at all: a reader never sees half a digest
    except OSError:
        pass
    return dropped
