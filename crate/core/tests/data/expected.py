#!/usr/bin/env python3
"""Independent reference for the L-system engine's tests.

Writes lsystem_expected.txt next to this file: one line per case,

    name <TAB> steps <TAB> modules <TAB> fnv1a64(printed string) <TAB> printed string or '-'

computed by plain string rewriting written here from ABOP (Prusinkiewicz & Lindenmayer,
"The Algorithmic Beauty of Plants"), sharing no code with the Rust engine. Parametric
systems are written as Python functions; numbers print as Rust's f64 Display does
(shortest round-trip digits, no exponent, integers without '.0').

Run: python3 crate/core/tests/data/expected.py
"""
from decimal import Decimal
import os

FNV_OFFSET, FNV_PRIME, MASK = 0xCBF29CE484222325, 0x100000001B3, (1 << 64) - 1


def fnv1a64(text):
    h = FNV_OFFSET
    for b in text.encode("utf-8"):
        h = ((h ^ b) * FNV_PRIME) & MASK
    return h


def rust_f64(x):
    """Rust's `{}` for f64: shortest round-trip digits, plain decimal notation."""
    s = format(Decimal(repr(float(x))), "f")
    if "." in s:
        s = s.rstrip("0").rstrip(".")
    return s


# ---- bracketed OL-systems (ABOP §1.6), plain string rewriting ------------------------

def derive_ol(axiom, rules, n):
    s = axiom
    for _ in range(n):
        s = "".join(rules.get(c, c) for c in s)
    return s


BRACKETED = {
    # ABOP Fig. 1.24 a-f
    "abop-1.24a": ("F", {"F": "F[+F]F[-F]F"}, 5),
    "abop-1.24b": ("F", {"F": "F[+F]F[-F][F]"}, 5),
    "abop-1.24c": ("F", {"F": "FF-[-F+F+F]+[+F-F-F]"}, 4),
    "abop-1.24d": ("X", {"X": "F[+X]F[-X]+X", "F": "FF"}, 7),
    "abop-1.24e": ("X", {"X": "F[+X][-X]FX", "F": "FF"}, 7),
    "abop-1.24f": ("X", {"X": "F-[[X]+X]+F[+FX]-X", "F": "FF"}, 5),
    # ABOP Fig. 1.25 bush
    "bush": ("A", {"A": "[&FL!A]/////'[&FL!A]///////'[&FL!A]", "F": "S/////F",
                   "S": "FL", "L": "['''^^{-f+f+f-|-f+f+f}]"}, 7),
}


# ---- context-sensitive rewriting with brackets (ABOP §1.8) ---------------------------

def matching(s):
    m, st = {}, []
    for i, c in enumerate(s):
        if c == "[":
            st.append(i)
        elif c == "]" and st:
            j = st.pop()
            m[i], m[j] = j, i
    return m


def left_ok(s, i, ctx, ign, m):
    j = i
    for want in reversed(ctx):
        while True:
            j -= 1
            if j < 0:
                return False
            c = s[j]
            if c == "]":
                if j not in m:
                    return False
                j = m[j]
                continue
            if c == "[" or c in ign:
                continue
            break
        if s[j] != want:
            return False
    return True


def right_ok(s, i, ctx, ign, m):
    j = i + 1
    for want in ctx:
        if want == "[":
            while j < len(s) and s[j] in ign:
                j += 1
            if j < len(s) and s[j] == "[":
                j += 1
                continue
            return False
        if want == "]":
            while True:
                if j >= len(s):
                    return False
                if s[j] == "]":
                    j += 1
                    break
                if s[j] == "[":
                    if j not in m:
                        return False
                    j = m[j] + 1
                    continue
                j += 1
            continue
        while True:
            if j >= len(s):
                return False
            c = s[j]
            if c == "[":
                if j not in m:
                    return False
                j = m[j] + 1
                continue
            if c == "]":
                return False
            if c in ign:
                j += 1
                continue
            break
        if s[j] != want:
            return False
        j += 1
    return True


def derive_cs(axiom, rules, ign, n):
    """rules: list of (left, pred, right, successor); '' = no context."""
    s = axiom
    for _ in range(n):
        m = matching(s)
        out = []
        for i, c in enumerate(s):
            for (lc, p, rc, succ) in rules:
                if p == c and left_ok(s, i, lc, ign, m) and right_ok(s, i, rc, ign, m):
                    out.append(succ)
                    break
            else:
                out.append(c)
        s = "".join(out)
    return s


FIG_1_31A = [  # ABOP Fig. 1.31a, #ignore + - F
    ("0", "0", "0", "0"), ("0", "0", "1", "1[+F1F1]"), ("0", "1", "0", "1"),
    ("0", "1", "1", "1"), ("1", "0", "0", "0"), ("1", "0", "1", "1F1"),
    ("1", "1", "0", "1"), ("1", "1", "1", "0"), ("", "+", "", "-"), ("", "-", "", "+"),
]

CONTEXT = {
    "abop-1.31a": ("F1F1F1", FIG_1_31A, "+-F", 30),
    # ABOP §1.8's example string: S has left context BC and right context G[H]M.
    "context-branches": ("ABC[DE][SG[HI[JK]L]MNO]",
                         [("BC", "S", "G[H]M", "X"), ("A", "B", "", "Y"),
                          ("C", "D", "", "Z"), ("", "H", "]M", "W"), ("BC", "G", "", "V")],
                         "", 1),
    # Signal propagation (ABOP eq. 1.9 style): a moves right along a bracketed string.
    "signal": ("baaaaaaaa[aa]aaaa", [("b", "a", "", "b")], "", 12),
}


# ---- parametric systems (ABOP §1.10) as Python functions ----------------------------

def derive_param(axiom, step, n):
    s = list(axiom)
    for _ in range(n):
        out = []
        for m in s:
            out.extend(step(m))
        s = out
    return s


def printed(s):
    parts = []
    for sym, params in s:
        parts.append(sym)
        if params:
            parts.append("(" + ",".join(rust_f64(v) for v in params) + ")")
    return "".join(parts)


def binary_tree(m):
    R = 1.456
    sym, p = m
    if sym == "A" and len(p) == 1:
        s = p[0]
        return [("F", (s,)), ("[", ()), ("+", ()), ("A", (s / R,)), ("]", ()),
                ("[", ()), ("-", ()), ("A", (s / R,)), ("]", ())]
    return [m]


def honda(m):
    r1, r2, a0, a2, d, wr = 0.9, 0.6, 45.0, 45.0, 137.5, 0.707
    sym, p = m
    if sym == "A" and len(p) == 2:
        l, w = p
        return [("!", (w,)), ("F", (l,)), ("[", ()), ("&", (a0,)), ("B", (l * r2, w * wr)),
                ("]", ()), ("/", (d,)), ("A", (l * r1, w * wr))]
    if sym == "B" and len(p) == 2:
        l, w = p
        return [("!", (w,)), ("F", (l,)), ("[", ()), ("-", (a2,)), ("$", ()),
                ("C", (l * r2, w * wr)), ("]", ()), ("C", (l * r1, w * wr))]
    if sym == "C" and len(p) == 2:
        l, w = p
        return [("!", (w,)), ("F", (l,)), ("[", ()), ("+", (a2,)), ("$", ()),
                ("B", (l * r2, w * wr)), ("]", ()), ("B", (l * r1, w * wr))]
    return [m]


def growing_tree(m):
    d1, d2, a, lr, vr = 94.74, 132.63, 18.95, 1.109, 1.732
    sym, p = m
    if sym == "A" and not p:
        br = [("[", ()), ("&", (a,)), ("F", (50.0,)), ("A", ()), ("]", ())]
        return ([("!", (vr,)), ("F", (50.0,))] + br + [("/", (d1,))] + br
                + [("/", (d2,))] + br)
    if sym == "F" and len(p) == 1:
        return [("F", (p[0] * lr,))]
    if sym == "!" and len(p) == 1:
        return [("!", (p[0] * vr,))]
    return [m]


def crocus(m):
    Ta, TL, TK = 7.0, 9.0, 5.0
    sym, p = m
    if sym == "a" and len(p) == 1:
        t = p[0]
        if t < Ta:
            return [("F", (1.0,)), ("[", ()), ("&", (30.0,)), ("~", ()), ("L", (0.0,)),
                    ("]", ()), ("/", (137.5,)), ("a", (t + 1,))]
        if t == Ta:
            return [("F", (20.0,)), ("A", ())]
    if sym == "A" and not p:
        return [("~", ()), ("K", (0.0,))]
    if sym == "L" and len(p) == 1 and p[0] < TL:
        return [("L", (p[0] + 1,))]
    if sym == "K" and len(p) == 1 and p[0] < TK:
        return [("K", (p[0] + 1,))]
    if sym == "F" and len(p) == 1 and p[0] < 2:
        return [("F", (p[0] + 0.2,))]
    return [m]


PARAMETRIC = {
    "binary-tree": ([("A", (1.0,))], binary_tree, 10),
    "honda": ([("A", (1.0, 10.0))], honda, 10),
    "growing-tree": ([("!", (1.0,)), ("F", (200.0,)), ("/", (45.0,)), ("A", ())], growing_tree, 7),
    "crocus": ([("a", (1.0,))], crocus, 14),
}

SHOW = 3000  # print strings up to this length in full


def main():
    rows = []
    for name, (ax, rules, n) in BRACKETED.items():
        for k in sorted({1, 2, n}):
            s = derive_ol(ax, rules, k)
            rows.append((f"{name}", k, len(s), fnv1a64(s), s if len(s) <= SHOW else "-"))
    for name, (ax, rules, ign, n) in CONTEXT.items():
        for k in sorted({1, n}):
            s = derive_cs(ax, rules, ign, k)
            rows.append((name, k, len(s), fnv1a64(s), s if len(s) <= SHOW else "-"))
    for name, (ax, step, n) in PARAMETRIC.items():
        for k in sorted({1, 3, n}):
            s = derive_param(ax, step, k)
            text = printed(s)
            rows.append((name, k, len(s), fnv1a64(text), text if len(text) <= SHOW else "-"))
    out = os.path.join(os.path.dirname(os.path.abspath(__file__)), "lsystem_expected.txt")
    with open(out, "w", encoding="utf-8") as f:
        f.write("# generated by expected.py: name, steps, modules, fnv1a64 of the printed string, string\n")
        for r in rows:
            f.write("\t".join([r[0], str(r[1]), str(r[2]), f"{r[3]:016x}", r[4]]) + "\n")
    print(f"wrote {len(rows)} cases to {out}")


if __name__ == "__main__":
    main()
