"""What produced a result: fingerprints of the code, of a robot's files and of a spec.

A campaign's episode key and a study's storage carry these, so a result made by other code, by
an edited URDF or by another spec is never presented as this one's.

- `code_fingerprint()`: the package version and a hash of every source file of `smc_pin`
  (`*.py`, in path order). It changes with any edit, committed or not (a git revision would
  miss an uncommitted one and is absent from an installed wheel).
- `robot_fingerprint(name_or_path)`: a hash of the robot's URDF file and, for a robot known by
  name, of its registry entry (locked joints, home).
- `spec_fingerprint(obj)`: a hash of a spec dataclass's fields.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
from pathlib import Path
from typing import Any

from smc_pin._version import __version__

__all__ = ["code_fingerprint", "robot_fingerprint", "spec_fingerprint"]

_PACKAGE = Path(__file__).resolve().parents[1]


def _sha(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()[:16]


@functools.lru_cache(maxsize=1)
def code_fingerprint() -> str:
    """`"<version>+<hash of the sources>"`, e.g. `"0.1.0+3f2a9c0b1d4e5f60"` (cached)."""
    digest = hashlib.sha256()
    for path in sorted(_PACKAGE.rglob("*.py")):
        digest.update(path.relative_to(_PACKAGE).as_posix().encode())
        digest.update(b"\0")
        digest.update(path.read_bytes())
    return f"{__version__}+{digest.hexdigest()[:16]}"


def robot_fingerprint(robot: str) -> str:
    """A hash of what `load_robot(robot)` reads for the dynamics: the URDF file (and entry).

    Args:
        robot: a name of `smc_pin.robot.known_robots()` or a URDF path.

    Raises:
        ConfigurationError: a name that is neither known nor a readable file.
    """
    from smc_pin.errors import ConfigurationError
    from smc_pin.robot import known_robots

    entry = known_robots().get(robot)
    path = Path(robot) if entry is None else entry.urdf
    try:
        content = path.read_bytes()
    except OSError as exc:
        raise ConfigurationError(f"cannot read the robot file {path}: {exc}") from None
    extra = b"" if entry is None else repr((entry.locked_joints, entry.home)).encode()
    return _sha(content + b"\0" + extra)


def spec_fingerprint(spec: Any) -> str:
    """A hash of a (nested) dataclass's fields, JSON-encoded with sorted keys."""
    is_instance = dataclasses.is_dataclass(spec) and not isinstance(spec, type)
    data = dataclasses.asdict(spec) if is_instance else spec
    return _sha(json.dumps(data, sort_keys=True, default=str).encode())
