#!/usr/bin/env python3
"""Checks who includes whom in jamix against docs/ARCHITECTURE.md's rules.

The modules (dem/, arches/, mapping/, study/) and the rooms of study/
(study/<room>/ with its headers in study/include/jamix/study/<room>/) may
include only what their rule allows. Every #include of every source and
header under them is read: "jamix/<module>/..." and "jamix/study/<room>/..."
by name, a quoted include that names a file beside the includer by where
that file lies, and a few libraries by name (CLI11, cairo, toml++), each
kept to the one room whose work it is.

  python3 tools/check_includes.py [--root DIR]

Prints one line per include that breaks a rule, naming the file, the line,
the include and the rule, and exits with status 1; prints a summary and
exits with 0 when none does. Run by CTest (tests/CMakeLists.txt), so CI
fails on a broken rule. tests and bench may include anything and are not read.
"""
import argparse
import pathlib
import re
import sys

MODULES = ("dem", "arches", "mapping", "study")

# Each module and the modules it may include besides itself.
MODULE_RULES = {
    "dem": ((), "dem includes nothing from the other modules"),
    "arches": (("dem",), "arches (an analyzer) may include dem only"),
    "mapping": (("dem",), "mapping may include only dem's errors, Vec3 and geometry headers"),
    "study": (("dem", "arches", "mapping"), "study may include every module"),
}
# Of dem, mapping may include only these headers.
MAPPING_DEM_HEADERS = {"jamix/dem/errors.hpp", "jamix/dem/vec3.hpp", "jamix/dem/silo_geometry.hpp"}

# Each room of study/ and the rooms it may include besides itself, lowest
# first: a room includes only rooms listed before it.
ROOM_RULES = {
    "analysis": ((), "analysis reads what a run wrote and never includes the run: "
                     "it may include no other room of study"),
    "plot": (("analysis",), "plot only draws: it may include analysis, no other room"),
    "run": (("analysis", "plot"), "run runs a scene on the DEM: it may include analysis and plot, "
                                  "never models, sweeps or cli"),
    "models": (("run", "analysis", "plot"), "models produce the same outputs as a run, through run's "
                                            "recorder and run state: they may include run, analysis and plot, "
                                            "never sweeps or cli"),
    "sweeps": (("models", "run", "analysis", "plot"), "sweeps run many scenes and report on them: "
                                                      "they may include every room but cli"),
    "cli": (("sweeps", "models", "run", "analysis", "plot"), "cli may include every room; no room includes cli"),
}

# Libraries kept to one room: (include prefix, the room, the rule).
LIBRARY_RULES = (
    ("CLI/", "cli", "the CLI is the only place that parses argv: CLI11 only in cli"),
    ("cairo", "plot", "plot is the only place that draws: cairo only in plot"),
    ("toml++/", "run", "run reads the scene files: toml++ only in run"),
)

SOURCE_SUFFIXES = {".cpp", ".cc", ".hpp", ".h", ".inc"}
INCLUDE = re.compile(r'^\s*#\s*include\s*([<"])([^>"]+)[>"]')


class Place:
    """Where a file lies: its module and, in study, its room ("" outside a room)."""

    def __init__(self, module, room=""):
        self.module, self.room = module, room

    def name(self):
        return f"{self.module}/{self.room}" if self.room else self.module


def place_of_path(rel):
    """The Place of a file at `rel` (relative to the root), or None outside the modules."""
    parts = rel.parts
    if not parts or parts[0] not in MODULES:
        return None
    if parts[0] != "study":
        return Place(parts[0])
    if len(parts) >= 5 and parts[1:4] == ("include", "jamix", "study"):
        return Place("study", parts[4] if len(parts) > 5 else "")
    return Place("study", parts[1] if len(parts) > 2 else "")


def place_of_include(name):
    """The Place a "jamix/..." include names, or None for any other name."""
    parts = name.split("/")
    if len(parts) < 3 or parts[0] != "jamix" or parts[1] not in MODULES:
        return None
    if parts[1] != "study":
        return Place(parts[1])
    return Place("study", parts[2] if len(parts) > 3 else "")


def check_file(root, path, problems):
    """Appends "FILE:LINE: ..." for each include of `path` that breaks a rule; returns the includes read."""
    rel = path.relative_to(root)
    here = place_of_path(rel)
    if here.module == "study" and here.room not in ROOM_RULES:
        where = f"study/{here.room}" if here.room else "study/ itself"
        problems.append(f"{rel}: lies in {where}, which is no room of study "
                        f"(rooms: {', '.join(ROOM_RULES)}; docs/ARCHITECTURE.md)")
        return 0
    count = 0
    for number, line in enumerate(path.read_text(errors="replace").splitlines(), start=1):
        m = INCLUDE.match(line)
        if not m:
            continue
        count += 1
        quote, name = m.groups()
        shown = f'"{name}"' if quote == '"' else f"<{name}>"
        target = place_of_include(name)
        if target is None and quote == '"':
            beside = (path.parent / name).resolve()
            if beside.is_file() and beside.is_relative_to(root):
                target = place_of_path(beside.relative_to(root))
        broken = rule_broken(here, target, name)
        if broken:
            problems.append(f"{rel}:{number}: includes {shown}, which breaks the rule of {here.name()}: {broken}")
    return count


def rule_broken(here, target, name):
    """The rule that `here` including `name` (at `target`, None for a library) breaks, or None."""
    if target is None:
        for prefix, room, rule in LIBRARY_RULES:
            if name.startswith(prefix) and not (here.module == "study" and here.room == room):
                return rule
        return None
    if target.module != here.module:
        allowed, rule = MODULE_RULES[here.module]
        if target.module not in allowed:
            return rule
        if here.module == "mapping" and name.startswith("jamix/") and name not in MAPPING_DEM_HEADERS:
            return rule
        return None
    if here.module != "study" or target.room == here.room:
        return None
    if target.room not in ROOM_RULES:
        return (f"every study header lies in a room (include \"jamix/study/<room>/...\"; "
                f"rooms: {', '.join(ROOM_RULES)})")
    allowed, rule = ROOM_RULES[here.room]
    return None if target.room in allowed else rule


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--root", default=pathlib.Path(__file__).resolve().parent.parent, type=pathlib.Path,
                        help="the tree to check (default: this checkout)")
    root = parser.parse_args().root.resolve()
    problems, files, includes = [], 0, 0
    for module in MODULES:
        for path in sorted((root / module).rglob("*")):
            if path.is_file() and path.suffix in SOURCE_SUFFIXES:
                files += 1
                includes += check_file(root, path, problems)
    for p in problems:
        print(p)
    if problems:
        print(f"check_includes: {len(problems)} include(s) break docs/ARCHITECTURE.md's rules")
        return 1
    if files == 0:
        print(f"check_includes: no sources under {root}")
        return 1
    print(f"check_includes: {files} files, {includes} includes, every one allowed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
