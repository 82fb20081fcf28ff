#!/usr/bin/env python3
"""The include check must fail where a rule is broken: tools/check_includes.py
run on tests/data/include_rules (three forbidden includes: analysis including
run by name and by a relative path, CLI11 outside cli) exits with status 1 and
reports exactly those three, each with its file, line, include and rule.

  python3 tests/include_rules/test_check_includes.py CHECKER FIXTURE_ROOT
"""
import subprocess
import sys

ANALYSIS_RULE = "analysis reads what a run wrote and never includes the run"
CLI_RULE = "the CLI is the only place that parses argv: CLI11 only in cli"
EXPECTED = [
    ("study/analysis/reads_the_run.cpp:3:", '"jamix/study/run/scene.hpp"', ANALYSIS_RULE),
    ("study/analysis/reads_the_run.cpp:4:", '"../run/recorder.hpp"', ANALYSIS_RULE),
    ("study/models/parses_argv.cpp:2:", "<CLI/CLI.hpp>", CLI_RULE),
]


def main():
    checker, fixture = sys.argv[1], sys.argv[2]
    result = subprocess.run([sys.executable, checker, "--root", fixture], capture_output=True, text=True)
    out = result.stdout + result.stderr
    failures = []
    if result.returncode != 1:
        failures.append(f"exit status {result.returncode}, expected 1")
    reported = [line for line in out.splitlines() if ": includes " in line]
    if len(reported) != len(EXPECTED):
        failures.append(f"{len(reported)} includes reported, expected {len(EXPECTED)}")
    for where, include, rule in EXPECTED:
        if not any(line.startswith(where) and include in line and rule in line for line in reported):
            failures.append(f"no line '{where} ... {include} ... {rule}'")
    if failures:
        print("check_includes.py on the fixture:\n" + out)
        for f in failures:
            print("FAILED: " + f)
        return 1
    print(f"the fixture's {len(EXPECTED)} forbidden includes are reported with file, line, include and rule")
    return 0


if __name__ == "__main__":
    sys.exit(main())
