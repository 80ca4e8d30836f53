#!/usr/bin/env python3
"""Fails when a C++ function body in src/ or include/ is longer than a limit.

usage: check_function_length.py [--limit N] [--self-test] [PATH ...]
PATHs (default: src include under the repository root) are files or folders; every .cc,
.cpp and .h file in them is scanned. A function's length counts the lines from its
opening brace to its closing brace. Lambdas and local classes count toward the function
that holds them. Prints one line per long function and exits 1 if there is any.

A scanner, not a parser: comments, string and character literals and preprocessor lines
are blanked first, then braces are matched, and a brace opens a function when the text
before it ends like a function head (a closing parenthesis, maybe followed by qualifiers,
a trailing return type or a constructor's initialiser list).
"""
import argparse
import os
import re
import sys

DEFAULT_LIMIT = 120
EXTENSIONS = (".cc", ".cpp", ".h")

_RAW_STRING = re.compile(r'R"([^()\\ ]{0,16})\((?:.|\n)*?\)\1"')
_TOKEN = re.compile(r'//[^\n]*|/\*(?:.|\n)*?\*/|"(?:\\.|[^"\\\n])*"|\'(?:\\.|[^\'\\\n])*\'')
_PREPROCESSOR = re.compile(r"^[ \t]*#(?:[^\n]*\\\n)*[^\n]*", re.M)
# namespace / class / struct / union / enum heads, and extern "C" blocks.
_CONTAINER = re.compile(r'\b(?:namespace|class|struct|union|enum)\b[^;(){}]*$|\bextern\s*""\s*$')
# ...) const noexcept override final -> Type   or   ...) : member_(x), other_{y}
_FUNCTION = re.compile(
    r"\)\s*(?:const\b|noexcept\b(?:\([^()]*\))?|override\b|final\b|mutable\b|&&|&|\s)*"
    r"(?:->\s*[\w:<>,&*\s]+)?$"
    r"|\)\s*:\s*[\w:]+\s*[({](?:.|\n)*$")


def _blank(match):
    """The match with every character but newlines replaced by a space."""
    return re.sub(r"[^\n]", " ", match.group(0))


def strip_code(text):
    """Text with comments, literals and preprocessor lines blanked, line numbers kept."""
    text = _RAW_STRING.sub(_blank, text)
    text = _TOKEN.sub(lambda m: _blank(m) if m.group(0).startswith("/") else
                      m.group(0)[0] + " " * (len(m.group(0)) - 2) + m.group(0)[-1], text)
    return _PREPROCESSOR.sub(_blank, text)


def function_name(head):
    """The name before the parameter list of a function head, or '?'."""
    flat = " ".join(head.split())
    depth = 0
    # The parameter list is the last top-level parenthesis group before any initialiser.
    for i in range(len(flat) - 1, -1, -1):
        if flat[i] == ")":
            depth += 1
        elif flat[i] == "(":
            depth -= 1
            if depth == 0:
                match = re.search(r"([~\w:]+(?:<[^()]*>)?|operator\s*\S+)\s*$", flat[:i])
                if match:
                    name = match.group(1)
                    if name not in ("if", "for", "while", "switch", "catch"):
                        return name
    return "?"


def long_functions(text, limit):
    """(first line, length, name) of every function in text longer than limit lines."""
    code = strip_code(text)
    found = []
    stack = []  # (kind, line) with kind "container", "function" or "block"
    line = 1
    head_start = 0
    for i, ch in enumerate(code):
        if ch == "\n":
            line += 1
        elif ch == ";":
            head_start = i + 1
        elif ch == "{":
            head = code[head_start:i]
            if any(kind == "function" for kind, _, _ in stack):
                kind = "block"
            elif _CONTAINER.search(" ".join(head.split())):
                kind = "container"
            elif _FUNCTION.search(head.rstrip()):
                kind = "function"
            else:
                kind = "block"
            stack.append((kind, line, function_name(head) if kind == "function" else ""))
            head_start = i + 1
        elif ch == "}":
            if stack:
                kind, start, name = stack.pop()
                length = line - start + 1
                if kind == "function" and length > limit:
                    found.append((start, length, name))
            head_start = i + 1
    return found


def source_files(paths):
    for path in paths:
        if os.path.isfile(path):
            yield path
            continue
        for folder, dirs, files in os.walk(path):
            dirs.sort()
            for name in sorted(files):
                if name.endswith(EXTENSIONS):
                    yield os.path.join(folder, name)


def self_test():
    """The scanner finds a long function (and only that) in code made to trip it up."""
    body = "\n".join("  x += %d;  // }" % i for i in range(130))
    code = (
        '#include <string>\n#define BRACE {\nnamespace n {\nstruct S {\n'
        '  int Short() const { return 1; }\n};\n'
        'const char* s = "}{";\nchar c = \'{\';\n'
        'int Long(int x) {\n  auto f = [](int y) { return y; };\n  if (x) {\n' + body +
        '\n  }\n  return f(x);\n}\n'
        'S::S() : a_(1), b_{2} {\n  /* { */\n}\n}  // namespace n\n')
    found = long_functions(code, 120)
    expected_start = code[:code.index("int Long")].count("\n") + 1
    ok = (len(found) == 1 and found[0][0] == expected_start and found[0][2] == "Long" and
          found[0][1] == 130 + 6 and not long_functions(code, 140))
    print("self-test %s: %s" % ("passed" if ok else "FAILED", found))
    return ok


def main():
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--limit", type=int, default=DEFAULT_LIMIT, help="most lines allowed")
    parser.add_argument("--self-test", action="store_true", help="check the scanner first")
    parser.add_argument("paths", nargs="*", help="files or folders (default: src include)")
    args = parser.parse_args()
    if args.self_test and not self_test():
        return 1
    paths = args.paths or [os.path.join(root, "src"), os.path.join(root, "include")]
    over = []
    files = 0
    for path in source_files(paths):
        files += 1
        with open(path, encoding="utf-8", errors="replace") as f:
            for start, length, name in long_functions(f.read(), args.limit):
                over.append((os.path.relpath(path, root), start, length, name))
    for path, start, length, name in sorted(over, key=lambda o: -o[2]):
        print("%s:%d: %s is %d lines (limit %d)" % (path, start, name, length, args.limit))
    print("%d file(s) scanned, %d function(s) over %d lines" % (files, len(over), args.limit))
    return 1 if over else 0


if __name__ == "__main__":
    sys.exit(main())
