"""Robot files that test extras ship (example-robot-data): where they are, or None."""

from __future__ import annotations

import importlib.util
import site
from pathlib import Path

CASSIE = Path("cmeel.prefix/share/example-robot-data/robots/cassie_description/robots/cassie_v2.sdf")


def cassie_path() -> Path | None:
    """example-robot-data's ``cassie_v2.sdf``, searched in the site-packages folders, or None."""
    roots = set(site.getsitepackages())
    spec = importlib.util.find_spec("cmeel")
    if spec is not None and spec.submodule_search_locations:
        roots |= {str(Path(p).parent) for p in spec.submodule_search_locations}
    for root in sorted(roots):
        if (Path(root) / CASSIE).is_file():
            return Path(root) / CASSIE
    return None
