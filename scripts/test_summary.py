#!/usr/bin/env python3
"""The test run's summary line from ctest's JUnit report, with every skipped
test under its reason, so that a skip is never mistaken for a pass.

Usage: test_summary.py JUNIT_XML
"""
import collections
import sys
import xml.etree.ElementTree as ElementTree


def skip_reason(output):
    """The message GoogleTest prints after 'file:line: Skipped'."""
    lines = output.splitlines()
    for i, line in enumerate(lines[:-1]):
        if line.endswith(": Skipped"):
            return lines[i + 1].strip() or "no reason given"
    return "no reason given"


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__.strip())
    try:
        cases = ElementTree.parse(sys.argv[1]).getroot().iter("testcase")
    except (OSError, ElementTree.ParseError) as error:
        sys.exit(f"tests: no summary ({sys.argv[1]}: {error})")
    passed, failed = 0, []
    skipped = collections.defaultdict(list)
    for case in cases:
        name = case.get("name")
        if case.find("skipped") is not None:
            skipped[skip_reason(case.findtext("system-out") or "")].append(name)
        elif case.find("failure") is not None or case.find("error") is not None:
            failed.append(name)
        else:
            passed += 1
    total = passed + len(failed) + sum(len(names) for names in skipped.values())
    print(f"tests: {passed} passed, {sum(len(n) for n in skipped.values())} skipped, "
          f"{len(failed)} failed of {total}")
    for reason, names in sorted(skipped.items()):
        print(f"  skipped ({reason}): {', '.join(names)}")
    for name in failed:
        print(f"  failed: {name}")


if __name__ == "__main__":
    main()
