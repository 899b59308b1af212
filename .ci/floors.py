"""Print a pip constraints file pinning every declared dependency at its floor.

``python .ci/floors.py > floors.txt`` turns each ``name>=X`` of pyproject.toml's
``dependencies`` and ``dev`` extra into ``name==X``, so CI can install the project
at exactly the versions it declares it works with and run the suite there.
Requirements without a ``>=`` floor are left out (pip picks them freely).
"""

from __future__ import annotations

import re
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def floors(extras: tuple[str, ...] = ("dev",)) -> list[str]:
    """``name==floor`` for every requirement with a ``>=`` floor, in declaration order."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    reqs = list(project["dependencies"])
    for extra in extras:
        reqs += project["optional-dependencies"][extra]
    out = []
    for req in reqs:
        m = re.fullmatch(r"\s*([A-Za-z0-9_.\-]+)\s*>=\s*([0-9][0-9A-Za-z.]*)\s*", req)
        if m:
            out.append(f"{m.group(1)}=={m.group(2)}")
    return out


if __name__ == "__main__":
    sys.stdout.write("".join(line + "\n" for line in floors(tuple(sys.argv[1:]) or ("dev",))))
