"""The module map in ``pglab.go``'s docstring is the package: every module listed, under its sub-package."""

import pkgutil
import re

import pglab.go


def test_module_map_lists_every_module_under_its_sub_package():
    doc = pglab.go.__doc__
    listed = set()
    section = None
    for line in doc.splitlines():
        head = re.match(r"^(\w+)/\s", line)
        if head:
            section = head.group(1)
            continue
        entry = re.match(r"^    (\w+)\s", line)
        if entry and section:
            listed.add(f"{section}.{entry.group(1)}")
    walked = pkgutil.walk_packages(pglab.go.__path__, prefix="pglab.go.")
    modules = {info.name.removeprefix("pglab.go.") for info in walked if not info.ispkg}
    flat = {info.name for info in pkgutil.iter_modules(pglab.go.__path__) if not info.ispkg}
    assert not flat, f"modules outside a sub-package: {sorted(flat)}"
    assert listed == modules, f"missing from the map: {sorted(modules - listed)}; stale: {sorted(listed - modules)}"
