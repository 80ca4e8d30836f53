#!/usr/bin/env python3
"""Writes a JUnit XML file with one test case, for runs that are not gtests (fuzzing,
sanitizer runs), so that scripts/test_summary.py counts them.

usage: junit_case.py OUT.xml SUITE CASE passed|failed LOG_FILE [SECONDS]
The log's last 200 lines go into the case (as the failure message when it failed).
"""
import pathlib
import sys
import xml.etree.ElementTree as ET


def main():
    out, suite, case, status, log = sys.argv[1:6]
    seconds = sys.argv[6] if len(sys.argv) > 6 else "0"
    try:
        lines = pathlib.Path(log).read_text(errors="replace").splitlines()
    except OSError as e:
        lines = [f"no log: {e}"]
    text = "\n".join(lines[-200:])
    failed = status != "passed"
    suites = ET.Element("testsuites")
    s = ET.SubElement(suites, "testsuite", name=suite, tests="1",
                      failures="1" if failed else "0", time=seconds)
    c = ET.SubElement(s, "testcase", classname=suite, name=case, time=seconds)
    if failed:
        ET.SubElement(c, "failure", message=f"{case} failed").text = text
    ET.SubElement(c, "system-out").text = text
    ET.ElementTree(suites).write(out, encoding="unicode", xml_declaration=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
