#!/usr/bin/env python3
"""The import graph of core/src/ and src/: circles and arrows that point up the layers.

Reads every `core/src/**/*.rs` and `src/**/*.rs` (the two crates' lib.rs only declare and
re-export modules), takes each path that starts with `crate::`, `super::` or `self::`
(in `use` items and in code; comments and strings are skipped) and resolves it to the file
module it names, following the `pub use` re-exports of a folder's mod.rs. Then it reports

- circles between the files of one folder (a folder's mod.rs is its front door: its own
  re-exports are not arrows, what else it uses is),
- circles between the top-level modules,
- arrows from a lower layer to a higher one (LAYERS below, low to high).

It prints each finding with the files and lines that make it, and exits 1 when there is one,
0 when there is none. Python 3.11, standard library only:

    python3 scripts/import-graph.py            # the findings, or "no circles, no back arrows"
    python3 scripts/import-graph.py --edges    # and every arrow found, file to file
"""

import re
import sys
from collections import defaultdict
from pathlib import Path

# Low to high: a module may use its own layer's and lower layers' modules, never a higher one.
LAYERS = [
    ["model", "solver", "signal"],
    ["diagnosis", "simulation", "plot"],
    ["assessment"],
    ["store"],
    ["jobs", "machines"],
    ["app"],
    ["api", "cli"],
]
# Pairs on one layer that may not use each other at all.
STRANGERS = [("jobs", "machines")]

LAYER_OF = {name: rank for rank, names in enumerate(LAYERS) for name in names}
ROOT = Path(__file__).resolve().parent.parent
# The core crate's modules and the service crate's share one namespace: src/lib.rs re-exports
# the core's modules under their own names, so `crate::model` in src/ is core/src/model.
SOURCES = [ROOT / "core" / "src", ROOT / "src"]
IDENT = r"[A-Za-z_][A-Za-z0-9_]*"


def module_of(path):
    """The module path of a source file: src/a/b.rs and src/a/b/mod.rs are ("a", "b")."""
    source = next(root for root in SOURCES if path.is_relative_to(root))
    parts = list(path.relative_to(source).with_suffix("").parts)
    if parts[-1] in ("mod", "lib"):
        parts.pop()
    return tuple(parts)


def code_only(text):
    """The text with comments, strings and char literals blanked, newlines kept."""
    out, i, n = [], 0, len(text)
    while i < n:
        c = text[i]
        if text.startswith("//", i):
            j = text.find("\n", i)
            j = n if j < 0 else j
            out.append(" " * (j - i))
            i = j
        elif text.startswith("/*", i):
            depth, j = 1, i + 2
            while j < n and depth:
                if text.startswith("/*", j):
                    depth, j = depth + 1, j + 2
                elif text.startswith("*/", j):
                    depth, j = depth - 1, j + 2
                else:
                    j += 1
            out.append(re.sub(r"[^\n]", " ", text[i:j]))
            i = j
        elif m := re.match(r'b?r(#*)"', text[i:i + 300]):
            end = text.find('"' + m.group(1), i + m.end())
            j = n if end < 0 else end + 1 + len(m.group(1))
            out.append(re.sub(r"[^\n]", " ", text[i:j]))
            i = j
        elif c == '"':
            j = i + 1
            while j < n and text[j] != '"':
                j += 2 if text[j] == "\\" else 1
            out.append(re.sub(r"[^\n]", " ", text[i:j + 1]))
            i = j + 1
        elif m := re.match(r"'(\\.[^']*|[^\\'])'", text[i:i + 12]):
            out.append(" " * m.end())
            i += m.end()
        else:
            out.append(c)
            i += 1
    return "".join(out)


def inline_modules(code):
    """(start, end, name) of each inline `mod name { … }` in the code."""
    spans = []
    for m in re.finditer(rf"\bmod\s+({IDENT})\s*\{{", code):
        depth, j = 1, m.end()
        while j < len(code) and depth:
            depth += {"{": 1, "}": -1}.get(code[j], 0)
            j += 1
        spans.append((m.start(), j, m.group(1)))
    return spans


def expand_tree(tree):
    """The paths of a use tree: `a::{b, c::{d, e}}` is a::b, a::c::d, a::c::e."""
    tree = re.sub(r"\s+", "", tree)
    if "{" not in tree:
        return [tree]
    head, rest = tree.split("{", 1)
    body = rest[: rest.rfind("}")]
    parts, depth, start = [], 0, 0
    for i, c in enumerate(body):
        depth += {"{": 1, "}": -1}.get(c, 0)
        if c == "," and depth == 0:
            parts.append(body[start:i])
            start = i + 1
    parts.append(body[start:])
    return [p for part in parts if part for p in expand_tree(head + part)]


def paths_in(code):
    """(offset, path, is_reexport) of each crate-relative path in the code."""
    found, covered = [], []
    use_item = rf"(\bpub(?:\([^)]*\))?\s+)?\buse\s+([^;]+);"
    for m in re.finditer(use_item, code):
        covered.append((m.start(), m.end()))
        for path in expand_tree(m.group(2)):
            path = re.sub(r"\bas\b.*$", "", path.replace(" ", ""))
            found.append((m.start(), path, bool(m.group(1))))
    for m in re.finditer(rf"\b(?:crate|super|self)(?:::{IDENT})+", code):
        if not any(a <= m.start() < b for a, b in covered):
            found.append((m.start(), m.group(0), False))
    return found


class Graph:
    def __init__(self):
        self.files = {
            module_of(p): p
            for root in SOURCES
            for p in sorted(root.rglob("*.rs"))
            if p.name != "main.rs" and module_of(p) != ()
        }
        self.reexports = defaultdict(dict)  # module -> name -> absolute path
        self.raw = []  # (module, scope, offset, line, path, is_reexport)
        for module, path in self.files.items():
            text = path.read_text()
            code = code_only(text)
            spans = inline_modules(code)
            for offset, use, pub in paths_in(code):
                scope = module + tuple(n for a, b, n in spans if a <= offset < b)
                line = text.count("\n", 0, offset) + 1
                self.raw.append((module, scope, line, use, pub))
        for module, scope, _, use, pub in self.raw:
            absolute = self.absolute(scope, use)
            if pub and absolute and scope == module and absolute[-1] not in ("*", "self"):
                self.reexports[module][absolute[-1]] = absolute

    def absolute(self, scope, use):
        """The path from the crate root, or None for an outside crate."""
        segments = use.split("::")
        if segments[0] == "crate":
            return tuple(segments[1:])
        base = list(scope)
        if segments[0] not in ("self", "super"):
            # A path from the current module: only a child module or a name it re-exports.
            if tuple(base + segments[:1]) in self.files:
                return tuple(base + segments)
            return None
        while segments and segments[0] in ("self", "super"):
            if segments.pop(0) == "super":
                base.pop()
        return tuple(base + segments)

    def target(self, absolute):
        """The file module a path names, following re-exports of the modules on the way."""
        for _ in range(10):
            prefix = max((absolute[:k] for k in range(len(absolute) + 1)
                          if absolute[:k] in self.files), key=len)
            rest = absolute[len(prefix):]
            via = self.reexports.get(prefix, {}).get(rest[0]) if rest else None
            if via is None or via[: len(prefix)] == prefix and len(via) <= len(prefix) + 1:
                return prefix
            absolute = via + rest[1:]
        return prefix

    def edges(self):
        """(from module, to module, line, is_reexport) of every arrow between two files."""
        for module, scope, line, use, pub in self.raw:
            absolute = self.absolute(scope, use)
            if absolute is None:
                continue
            to = self.target(absolute)
            if to != module and to:
                yield module, to, line, pub and scope == module


def circles(nodes, arrows):
    """The strongly connected parts of more than one node (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(arrows.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            part = []
            while True:
                w = stack.pop()
                on.discard(w)
                part.append(w)
                if w == v:
                    break
            if len(part) > 1:
                out.append(sorted(part))

    for v in sorted(nodes):
        if v not in index:
            visit(v)
    return out


def name(module):
    return "::".join(module) or "crate"


def where(graph, evidence, a, b):
    lines = sorted(evidence[(a, b)])[:3]
    return f"{name(a)} -> {name(b)} ({graph.files[a].relative_to(ROOT)}:" \
        + ",".join(str(n) for n in lines) + ")"


def main():
    graph = Graph()
    folder = defaultdict(lambda: defaultdict(set))  # folder -> from -> to
    top = defaultdict(set)
    evidence = defaultdict(set)
    findings = []
    for a, b, line, reexport in graph.edges():
        evidence[(a, b)].add(line)
        if "--edges" in sys.argv:
            print(f"  {name(a)} -> {name(b)} :{line}")
        # Within a folder: the files (and child folders) under one parent module.
        common = 0
        while common < min(len(a), len(b)) and a[common] == b[common]:
            common += 1
        parent = a[:common]
        if common and a != parent:
            folder[parent][a[: common + 1]].add(b[: common + 1])
        if a[:1] != b[:1] and a and b:
            top[a[:1]].add(b[:1])
            evidence[(a[:1], b[:1])].add((a, b))
    for parent, arrows in sorted(folder.items()):
        nodes = set(arrows) | {n for tos in arrows.values() for n in tos}
        for part in circles(nodes, arrows):
            links = [where(graph, evidence, x, y) for x in part for y in arrows.get(x, ())
                     if y in part and (x, y) in evidence]
            findings.append(f"circle in {name(parent)}/: " + " <-> ".join(name(p) for p in part)
                            + "\n    " + "\n    ".join(links))
    for part in circles(set(top), top):
        findings.append("circle between top-level modules: "
                        + " <-> ".join(name(p) for p in part))
    for a, tos in sorted(top.items()):
        for b in sorted(tos):
            up = LAYER_OF.get(a[0], -1) < LAYER_OF.get(b[0], -1)
            strangers = (a[0], b[0]) in STRANGERS or (b[0], a[0]) in STRANGERS
            if up or strangers:
                files = sorted(evidence[(a, b)])
                detail = "; ".join(f"{graph.files[x].relative_to(ROOT)} uses {name(y)}"
                                   for x, y in files[:4])
                kind = "back arrow" if up else "forbidden arrow"
                findings.append(f"{kind} {name(a)} -> {name(b)}: {detail}")
    unlayered = sorted(m[0] for m in graph.files if m and m[0] not in LAYER_OF)
    for module in sorted(set(unlayered)):
        findings.append(f"module {module} has no layer in scripts/import-graph.py")
    for finding in findings:
        print(finding)
    if findings:
        print(f"{len(findings)} finding(s)")
        return 1
    print("no circles, no back arrows")
    return 0


if __name__ == "__main__":
    sys.exit(main())
