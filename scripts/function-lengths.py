#!/usr/bin/env python3
"""Lists the functions and lambdas of the libraries and apps/ longer than a limit (default 120 lines); exits 1 if any.

A function is a brace body at namespace or class scope that follows a parameter list; a lambda is a body that
follows a capture list (and optional parameters) inside a function. Comments, strings and character literals are
blanked first, so braces in them do not count. The length runs from the line of the name (or capture list) to the
closing brace. Usage: scripts/function-lengths.py [--limit N] [--top K] [DIR...]
"""
import argparse
import os
import re
import sys

DEFAULT_DIRS = ["acquisition", "analysis", "apps", "calibration", "compensation", "processing", "recordings",
                "report", "twin", "vision", "pipeline"]
CONTROL = {"if", "for", "while", "switch", "catch", "return", "sizeof", "decltype", "alignof", "noexcept",
           "static_assert", "defined", "requires"}
SCOPE_WORDS = re.compile(r"\b(namespace|class|struct|union|enum)\b[^;{}()]*$")


def blank(text):
    """Comments, string and char literals replaced by spaces (newlines kept)."""
    out = []
    i, n = 0, len(text)
    while i < n:
        c = text[i]
        if text.startswith("//", i):
            j = text.find("\n", i)
            j = n if j < 0 else j
            out.append(" " * (j - i))
            i = j
        elif text.startswith("/*", i):
            j = text.find("*/", i + 2)
            j = n if j < 0 else j + 2
            out.append(re.sub(r"[^\n]", " ", text[i:j]))
            i = j
        elif c == 'R' and text.startswith('R"', i) and (i == 0 or not (text[i - 1].isalnum() or text[i - 1] == '_')):
            m = re.match(r'R"([^(\s]*)\(', text[i:])
            if not m:
                out.append(c)
                i += 1
                continue
            end = text.find(")" + m.group(1) + '"', i)
            j = n if end < 0 else end + len(m.group(1)) + 2
            out.append(re.sub(r"[^\n]", " ", text[i:j]))
            i = j
        elif c in "\"'":
            if c == "'" and i > 0 and text[i - 1].isalnum():  # digit separator 1'000
                out.append(" ")
                i += 1
                continue
            j = i + 1
            while j < n and text[j] != c and text[j] != "\n":
                j += 2 if text[j] == "\\" else 1
            j = min(j + 1, n)
            out.append(" " * (j - i))
            i = j
        else:
            out.append(c)
            i += 1
    return "".join(out)


def matching_open(text, close_pos):
    depth = 0
    for k in range(close_pos, -1, -1):
        if text[k] == ")":
            depth += 1
        elif text[k] == "(":
            depth -= 1
            if depth == 0:
                return k
    return -1


QUALIFIERS = re.compile(r"(\s*(const|noexcept|override|final|mutable|volatile|&&|&|->\s*[\w:<>,\s\*&]+))*\s*$")


def matching_back(text, close_pos, o, c):
    depth = 0
    for k in range(close_pos, -1, -1):
        if text[k] == c:
            depth += 1
        elif text[k] == o:
            depth -= 1
            if depth == 0:
                return k
    return -1


def skip_initialisers(text, pos):
    """From just before a body's brace, walk back over a constructor's initialiser list (`: a_(x), b_{y}`); returns
    the position of the parameter list's closing parenthesis, or -1 if there is no initialiser list."""
    k = pos
    while True:
        while k >= 0 and text[k].isspace():
            k -= 1
        if k < 0 or text[k] not in ")}":
            return -1
        o = matching_back(text, k, "(" if text[k] == ")" else "{", text[k])
        if o < 0:
            return -1
        j = o - 1
        while j >= 0 and text[j].isspace():
            j -= 1
        m = re.search(r"[\w:<>]+$", text[max(0, j - 200):j + 1])
        if not m:
            return -1
        j -= len(m.group(0))
        while j >= 0 and text[j].isspace():
            j -= 1
        if j >= 0 and text[j] == ",":
            k = j - 1
            continue
        if j >= 0 and text[j] == ":" and (j == 0 or text[j - 1] != ":"):
            j -= 1
            while j >= 0 and text[j].isspace():
                j -= 1
            return j if j >= 0 and text[j] == ")" else -1
        return -1


def classify(text, brace):
    """'function', 'lambda' or None for the body opened at `brace`, and the position its length starts from."""
    head = text[max(0, brace - 400):brace]
    base = brace - len(head)
    stripped = QUALIFIERS.sub("", head)
    if stripped.endswith("]"):
        k = stripped.rfind("[")
        return ("lambda", base + k) if k >= 0 else (None, brace)
    init_close = skip_initialisers(text, base + len(stripped) - 1)
    if init_close >= 0:
        open_ = matching_open(text, init_close)
        return ("function", open_) if open_ >= 0 else (None, brace)
    if not stripped.endswith(")"):
        return None, brace
    close = base + len(stripped) - 1
    open_ = matching_open(text, close)
    if open_ < 0:
        return None, brace
    before = text[max(0, open_ - 200):open_].rstrip()
    if before.endswith("]"):
        k = before.rfind("[")
        return "lambda", open_ - len(before) + k
    word = re.search(r"([\w:~<>]+)\s*$", before)
    if not word:
        return None, brace
    name = word.group(1).split("::")[-1]
    if name in CONTROL:
        return None, brace
    return "function", open_


def measure(path):
    with open(path, encoding="utf-8", errors="replace") as f:
        text = blank(f.read())
    line_of = []
    ln = 1
    for ch in text:
        line_of.append(ln)
        if ch == "\n":
            ln += 1
    stack = []  # (kind, start position)
    found = []
    for pos, ch in enumerate(text):
        if ch == "{":
            in_body = any(k in ("function", "lambda") for k, _ in stack)
            head = text[max(0, pos - 300):pos]
            if not in_body and SCOPE_WORDS.search(head.split(";")[-1].split("}")[-1]):
                stack.append(("scope", pos))
                continue
            kind, start = classify(text, pos)
            if kind == "function" and in_body:
                kind = None  # a call with a braced argument or a local struct's method: part of the body
            stack.append((kind or "block", start))
        elif ch == "}" and stack:
            kind, start = stack.pop()
            if kind in ("function", "lambda"):
                name_m = re.search(r"([\w:~]+)\s*$", text[max(0, start - 200):start])
                name = name_m.group(1) if name_m and kind == "function" else "lambda"
                if kind == "function" and not name_m:
                    name = "?"
                found.append((line_of[pos] - line_of[start] + 1, path, line_of[start], kind, name))
    return found


def self_test():
    """The measure on made-up code: functions, methods, constructors with initialisers and lambdas are found with their
    lengths; control blocks, braces in strings and comments, and class bodies are not functions."""
    import tempfile
    body = "\n".join(["  x += 1;"] * 10)
    code = (
        "namespace n {\n"                                        # 1
        "int f(int x) {\n" + body + "\n  return x;\n}\n"      # 2-14: 13 lines
        "struct S {\n  S(int a) : a_(a), b_{a} {\n    if (a) {\n      a_ = 1;\n    }\n  }\n  int a_, b_;\n};\n"
        "void g() {\n  auto l = [&](int y) {\n    const char* s = \"{ not a brace\";\n    // }\n    return y;\n  };\n"
        "  for (int i = 0; i < 3; ++i) {\n  }\n}\n"
        "}  // namespace n\n")
    with tempfile.NamedTemporaryFile("w", suffix=".cc", delete=False) as f:
        f.write(code)
    got = {(k, n): length for length, _, _, k, n in measure(f.name)}
    os.unlink(f.name)
    want = {("function", "f"): 13, ("function", "S"): 5, ("lambda", "lambda"): 5, ("function", "g"): 9}
    if got != want:
        print(f"self-test failed: measured {got}, expected {want}", file=sys.stderr)
        return 1
    print("self-test passed", file=sys.stderr)
    return 0


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--limit", type=int, default=120)
    ap.add_argument("--top", type=int, default=0, help="print the K longest whatever the limit")
    ap.add_argument("--self-test", action="store_true", help="check the measure on made-up code, then exit")
    ap.add_argument("dirs", nargs="*")
    a = ap.parse_args()
    if a.self_test:
        return self_test()
    root = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..")
    dirs = a.dirs or [os.path.join(root, d) for d in DEFAULT_DIRS if os.path.isdir(os.path.join(root, d))]
    found = []
    for d in dirs:
        for dirpath, _, files in os.walk(d):
            for fn in files:
                if fn.endswith((".cc", ".hpp", ".cpp", ".h")):
                    found += measure(os.path.join(dirpath, fn))
    found.sort(reverse=True)
    over = [f for f in found if f[0] > a.limit]
    shown = found[:a.top] if a.top else over
    for n, path, line, kind, name in shown:
        print(f"{n:5d}  {os.path.relpath(path, root)}:{line}  {kind} {name}")
    if over:
        print(f"{len(over)} function(s) or lambda(s) over {a.limit} lines", file=sys.stderr)
        return 1
    print(f"no function or lambda over {a.limit} lines ({len(found)} measured)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
