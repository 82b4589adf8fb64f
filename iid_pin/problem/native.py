"""The per-point Functions compiled to C once, kept in an on-disk cache and loaded as CasADi externals.

The point physics, its Jacobian and its Hessian depend on the model and the contact/strength setup, not on
the mesh, the transcription or the objective, so one compiled library serves every solve of a model.
CasADi's SX virtual machine evaluates them ~20x slower than gcc -O1 code; compiling takes ~20-30 s.
The cache key is the SHA-256 of the serialized Functions, the compiler flags and the CasADi version.
"""

import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import casadi as ca

FLAGS = ("-O1", "-shared", "-fPIC")


def cache_dir() -> Path:
    """Where compiled libraries live: $IID_PIN_CACHE, else ~/.cache/iid_pin."""
    env = os.environ.get("IID_PIN_CACHE")
    return Path(env) if env else Path.home() / ".cache" / "iid_pin"


def compiler() -> str | None:
    """The C compiler to use ($CC, else gcc or cc on PATH), or None."""
    for name in (os.environ.get("CC"), "gcc", "cc"):
        if name and shutil.which(name):
            return shutil.which(name)
    return None


def compiled(functions: list, label: str, log=None) -> list | None:
    """The same Functions, compiled (from the cache when built before); None when no compiler is found or
    compiling fails (the caller keeps the SX Functions)."""
    cc = compiler()
    if cc is None:
        return None
    # serializing is 3x cheaper than generating the C source, which is only needed on a cache miss
    key_text = "\n".join([*(fn.serialize() for fn in functions), " ".join(FLAGS), ca.__version__])
    key = hashlib.sha256(key_text.encode()).hexdigest()[:20]
    library = cache_dir() / f"{label}_{key}.so"
    if not library.exists():
        gen = ca.CodeGenerator(f"{label}.c")
        for fn in functions:
            gen.add(fn)
        # CasADi finds jac_<name> in the library, so the first Function (the one inside the NLP's f and g,
        # which nlpsol differentiates once at set-up) has derivatives as an external
        gen.add(functions[0].jacobian())
        if not _build(cc, gen.dump(), library, label, log or sys.stderr):
            return None
    try:
        return [ca.external(fn.name(), str(library)) for fn in functions]
    except RuntimeError as exc:   # e.g. a library built on another machine sharing the home directory
        print(f"cannot load {library} ({str(exc).strip().splitlines()[-1]}); using CasADi's virtual machine",
              file=log or sys.stderr)
        return None


def _build(cc: str, source: str, library: Path, label: str, log) -> bool:
    """Compile ``source`` into ``library`` atomically (temporary file, then rename)."""
    try:
        library.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        print(f"cannot use the cache {library.parent} ({exc}); using CasADi's virtual machine", file=log)
        return False
    print(f"compiling the {label} functions once (cached in {library.parent}) ...", file=log, flush=True)
    with tempfile.TemporaryDirectory(dir=library.parent) as tmp:
        c_file, so_file = Path(tmp) / f"{label}.c", Path(tmp) / f"{label}.so"
        c_file.write_text(source)
        proc = subprocess.run([cc, *FLAGS, str(c_file), "-o", str(so_file), "-lm"], capture_output=True, text=True)
        if proc.returncode != 0:
            print(f"compiling failed, using CasADi's virtual machine: {proc.stderr.strip()[-500:]}", file=log)
            return False
        os.replace(so_file, library)
    return True
