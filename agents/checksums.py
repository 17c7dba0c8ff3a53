"""SHA-256 manifests (``SHA256SUMS``, ``sha256sum -c`` format) for model
and checkpoint files.

What a manifest proves: that the files are the ones its writer hashed.  A
manifest *beside* the files (a run directory's ``final/SHA256SUMS``)
detects corruption (a truncated copy, a flipped bit, a half-written
checkpoint), not tampering: whoever can change a file can re-hash it, and
the loader then unpickles it, which can run arbitrary code.  Only the
package's own manifest (``agents/pretrained/SHA256SUMS``, shipped with the
code) vouches for the shipped agents, and only as far as the package
itself is trusted.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

from .errors import ChecksumError

__all__ = ["SUMS_NAME", "ChecksumError", "sha256", "write_checksums", "verify_checksums"]

SUMS_NAME = "SHA256SUMS"


def sha256(path: Path) -> str:
    """Hex SHA-256 of the file at ``path``."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def write_checksums(directory: Path, names=None) -> Path:
    """Write ``directory/SHA256SUMS`` for ``names`` (paths relative to
    ``directory``; default every file below it but the manifest)."""
    directory = Path(directory)
    if names is None:
        names = sorted(str(p.relative_to(directory)) for p in directory.rglob("*")
                       if p.is_file() and p.name != SUMS_NAME)
    lines = [f"{sha256(directory / n)}  {n}\n" for n in names]
    target = directory / SUMS_NAME
    target.write_text("".join(lines))
    return target


def verify_checksums(directory: Path, required=()) -> dict:
    """Check every file listed in ``directory/SHA256SUMS`` and that each of
    ``required`` is listed; :class:`ChecksumError` naming the file otherwise.
    Returns ``{name: sha256}``.  Call before unpickling (see the module
    docstring for what this does and does not prove)."""
    directory = Path(directory)
    sums_path = directory / SUMS_NAME
    if not sums_path.is_file():
        raise ChecksumError(f"{sums_path} is missing: refusing to unpickle files that are not checksummed")
    sums = {}
    try:
        text = sums_path.read_text()
    except (OSError, UnicodeDecodeError) as e:
        raise ChecksumError(f"{sums_path} cannot be read: {e}") from None
    for line in text.splitlines():
        if not line.strip():
            continue
        digest, sep, name = line.partition("  ")
        name = name.strip()
        if not sep or len(digest) != 64 or not name or Path(name).is_absolute() or ".." in Path(name).parts:
            raise ChecksumError(f"{sums_path}: malformed line {line!r}")
        sums[name] = digest.strip()
    for name in required:
        if name not in sums:
            raise ChecksumError(f"{directory / name} is not listed in {sums_path}")
    for name, digest in sums.items():
        path = directory / name
        if not path.is_file():
            raise ChecksumError(f"{path} is missing (listed in {sums_path})")
        if sha256(path) != digest:
            raise ChecksumError(f"{path} does not match its SHA-256 in {sums_path}: "
                                "the file is corrupt or was changed")
    return sums
