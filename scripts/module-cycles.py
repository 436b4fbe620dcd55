#!/usr/bin/env python3
"""Import circles between the modules of one crate.

Usage: scripts/module-cycles.py CRATE_SRC_DIR [--tests] [--edges]

Reads every .rs file under the crate's src/ (not main.rs or src/bin: they are other crates),
collects the module paths each module names with `use crate::..`, `use super::..`, `use self::..`,
a child module's name at the start of a `use`, and inline `crate::..` / `super::..` paths; each
resolves to the longest prefix that is a module (an item re-exported by a `mod.rs` counts as
that `mod.rs`, which is where the path really goes through). A `mod child;` declaration is not an
import. Inline `#[cfg(test)] mod NAME { .. }` blocks are skipped unless --tests is given (then each is
a module of its own, a child of its file's).

Prints every strongly connected component with more than one module (a circle: each of them
imports, directly or through the others, one that imports it back) and exits 1 if there is one.
"""

import os
import re
import sys


def strip(text):
    """Drops comments, string and char literals (keeping line structure)."""
    out, i, n = [], 0, len(text)
    while i < n:
        c = text[i]
        if text.startswith("//", i):
            j = text.find("\n", i)
            i = n if j < 0 else j
        elif text.startswith("/*", i):
            j = text.find("*/", i + 2)
            i = n if j < 0 else j + 2
        elif c == '"' or (c == "r" and re.match(r'r#*"', text[i:])):
            m = re.match(r'r(#*)"', text[i:])
            if m and c == "r":
                end = '"' + m.group(1)
                j = text.find(end, i + len(m.group(0)))
                i = n if j < 0 else j + len(end)
            else:
                j = i + 1
                while j < n and text[j] != '"':
                    j += 2 if text[j] == "\\" else 1
                i = j + 1
            out.append('""')
        elif c == "'" and re.match(r"'(\\.|[^\\'])'", text[i:]):
            m = re.match(r"'(\\.[^']*|[^\\'])'", text[i:])
            i += len(m.group(0)) if m else 1
            out.append("' '")
        else:
            out.append(c)
            i += 1
    return "".join(out)


def module_of(src, path):
    rel = os.path.relpath(path, src)[:-3].split(os.sep)
    if rel[-1] in ("mod", "lib"):
        rel = rel[:-1]
    return tuple(rel)


def split_test_mods(text):
    """Cuts `#[cfg(test)] mod NAME { .. }` blocks out: (the rest, [(NAME, block body)])."""
    blocks = []
    while True:
        m = re.search(r"#\[cfg\(test\)\]\s*(#\[[^\]]*\]\s*)*(pub(\(\w+\))?\s+)?mod\s+(\w+)\s*\{", text)
        if not m:
            return text, blocks
        depth, j = 1, m.end()
        while j < len(text) and depth:
            depth += {"{": 1, "}": -1}.get(text[j], 0)
            j += 1
        blocks.append((m.group(4), text[m.end() : j - 1]))
        text = text[: m.start()] + text[j:]


def use_paths(tree):
    """Flattens a use tree (`a::{b, c::{d, self}}`) into segment lists."""
    tree = re.sub(r"\s+", "", tree)

    def parse(s, prefix):
        res, depth, start, parts = [], 0, 0, []
        for k, ch in enumerate(s):
            if ch == "{":
                depth += 1
            elif ch == "}":
                depth -= 1
            elif ch == "," and depth == 0:
                parts.append(s[start:k])
                start = k + 1
        parts.append(s[start:])
        for p in parts:
            if not p:
                continue
            if "{" in p:
                head, rest = p.split("{", 1)
                head = [x for x in head.split("::") if x]
                res += parse(rest[:-1], prefix + head)
            else:
                p = re.sub(r"\bas\w+$", "", p)
                segs = [x for x in p.split("::") if x]
                if segs == ["self"]:
                    res.append(prefix)
                else:
                    res.append(prefix + segs)
        return res

    return parse(tree, [])


def resolve(segs, here, modules):
    """Absolute module path for segments written in module `here`, or None if outside."""
    if not segs:
        return None
    if segs[0] == "crate":
        base, rest = (), segs[1:]
    elif segs[0] in ("super", "self"):
        base = here
        while segs and segs[0] in ("super", "self"):
            if segs[0] == "super":
                base = base[:-1]
            segs = segs[1:]
        rest = segs
    elif here + (segs[0],) in modules:
        base, rest = here, segs
    else:
        return None
    best = base
    for k in range(1, len(rest) + 1):
        if base + tuple(rest[:k]) in modules:
            best = base + tuple(rest[:k])
    return best


def main():
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    tests, show_edges = "--tests" in sys.argv, "--edges" in sys.argv
    src = args[0] if args else "src"
    files = []
    for root, _, names in os.walk(src):
        for f in names:
            p = os.path.join(root, f)
            rel = os.path.relpath(p, src)
            if f.endswith(".rs") and rel != "main.rs" and not rel.startswith("bin" + os.sep):
                files.append(p)
    modules = {module_of(src, p): p for p in files}
    edges = {m: set() for m in modules}
    sources = []
    for m, p in modules.items():
        with open(p, encoding="utf-8") as fh:
            text, blocks = split_test_mods(strip(fh.read()))
        sources.append((m, text))
        if tests:
            # A test module is a child of its file's module: `super::` is the file's module.
            for name, body in blocks:
                sources.append((m + (name,), body))
                edges.setdefault(m + (name,), set())
    for m, text in sources:
        found = []
        for u in re.finditer(r"\buse\s+([^;]+);", text):
            found += use_paths(u.group(1))
        for u in re.finditer(r"\b((?:crate|super|self)(?:::\w+)+)", text):
            found.append(u.group(1).split("::"))
        for segs in found:
            t = resolve(segs, m, modules)
            if t is not None and t != m:
                edges[m].add(t)
    if show_edges:
        for m in sorted(edges):
            print("::".join(m) or "crate", "->", ", ".join(sorted("::".join(t) or "crate" for t in edges[m])))
    # Tarjan's strongly connected components.
    index, low, stack, on, comps, counter = {}, {}, [], set(), [], [0]
    sys.setrecursionlimit(10000)

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in edges[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            comps.append(comp)

    for v in sorted(edges):
        if v not in index:
            visit(v)
    circles = [c for c in comps if len(c) > 1]
    for c in circles:
        print("circle:", " <-> ".join(sorted("::".join(x) or "crate" for x in c)))
    print(f"{len(edges)} modules, {sum(len(e) for e in edges.values())} imports, {len(circles)} circles")
    return 1 if circles else 0


if __name__ == "__main__":
    sys.exit(main())
