#!/usr/bin/env python3
"""Checks the room table of docs/architecture.md against the code.

1. Every header of include/dinemo/<room>/ (*.hpp, *.ipp) includes dinemo headers only from its
   own room and from the rooms the table's "may include" column lists for it.
2. Every room in the tree has a row, and every row names a room that exists.
3. Every room's umbrella header include/dinemo/<room>.hpp includes each of the room's headers.

Usage: check_rooms.py SOURCE_DIR. Exits 1 with one line per violation.
"""
import pathlib
import re
import sys

root = pathlib.Path(sys.argv[1])
inc = root / "include" / "dinemo"
doc = (root / "docs" / "architecture.md").read_text(encoding="utf-8")

# | `core/` | contents | may include | dependencies |  (a row may name two rooms: `a/`, `b/`)
allowed = {}
in_table = False
for line in doc.splitlines():
    if line.startswith("| room |"):
        in_table = True
        continue
    if in_table:
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if len(cells) < 3 or set(cells[0]) <= {"-", " "}:
            continue
        rooms = re.findall(r"`([a-z_]+)/`", cells[0])
        may = set(re.findall(r"`([a-z_]+)/`", cells[2]))
        for r in rooms:
            allowed[r] = may

errors = []
if not allowed:
    errors.append("docs/architecture.md: no room table found (a header row starting '| room |')")
tree_rooms = sorted(p.name for p in inc.iterdir() if p.is_dir())
for r in tree_rooms:
    if r not in allowed:
        errors.append(f"docs/architecture.md: room '{r}/' has no row in the room table")
for r in allowed:
    if r not in tree_rooms:
        errors.append(f"docs/architecture.md: the table names '{r}/', which is not a folder of include/dinemo")

pattern = re.compile(r'^\s*#\s*include\s+"dinemo/([a-z_]+)/([^"]+)"', re.M)
umbrella_pattern = re.compile(r'^\s*#\s*include\s+"dinemo/([a-z_]+/[^"]+)"', re.M)
for r in tree_rooms:
    headers = sorted(p for p in (inc / r).iterdir() if p.suffix in (".hpp", ".ipp"))
    for h in headers:
        for room, _ in pattern.findall(h.read_text(encoding="utf-8")):
            if room != r and room not in allowed.get(r, set()):
                errors.append(f"{h.relative_to(root)}: includes dinemo/{room}/, which room '{r}/' may not include")
    umbrella = inc / f"{r}.hpp"
    if not umbrella.exists():
        errors.append(f"include/dinemo/{r}.hpp: the room's umbrella header is missing")
        continue
    listed = set(umbrella_pattern.findall(umbrella.read_text(encoding="utf-8")))
    for h in headers:
        if h.suffix == ".hpp" and f"{r}/{h.name}" not in listed:
            errors.append(f"include/dinemo/{r}.hpp: the umbrella does not include dinemo/{r}/{h.name}")

errors = list(dict.fromkeys(errors))
for e in errors:
    print(e)
print(f"check_rooms: {len(tree_rooms)} rooms, {len(errors)} violations")
sys.exit(1 if errors else 0)
