#!/usr/bin/env python3
"""Writes the hostile corpus: documents and L-systems that a person, a broken exporter or
an attacker could hand to treesketch. Each case must either build within the build's
memory budget or be refused with a one-line error, fast, without a panic (see
crate/cli/tests/hostile.rs for the command line and tests/e2e/hostile.test.mjs for the
wasm API in the browser).

The small cases are kept in this folder (run it with no argument to write them again);
the large ones (100k strokes, 2M points, a 100 MB string, nesting a million deep) are
written on demand into a folder given as the argument, e.g. target/hostile:

    python3 tests/hostile/make.py               # the small cases, here
    python3 tests/hostile/make.py target/hostile  # the large ones, there

`expect.json` beside the cases says for each whether it builds ("built") or is refused
("refused"), so that a case that starts building, or stops, fails the tests; where the
command line and the wasm API differ, it says so for each ({"cli": …, "wasm": …}).
Deterministic: the same files every run.
"""
import json
import math
import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))

OAK = json.load(open(os.path.join(HERE, "../../static/examples/oak.json")))
TRUNK = [[400, 545], [400, 330], [401, 115]]


def doc(strokes, **extra):
    return json.dumps(dict(strokes=strokes, **extra))


def oak_with(**settings):
    d = json.loads(json.dumps(OAK))
    for k, v in settings.items():
        if isinstance(v, dict):
            d.setdefault("settings", {}).setdefault(k, {}).update(v)
        else:
            d.setdefault("settings", {})[k] = v
    return json.dumps(d)


def bushes(n, reach):
    strokes = [{"points": TRUNK}]
    for i in range(n):
        y = 520 - i * 1.3
        s = 1 if i % 2 else -1
        strokes.append({"tool": "lsystem", "lsystem": "bush",
                        "points": [[400, y], [400 + s * reach / 2, y - reach * 0.4], [400 + s * reach, y - reach * 0.75]]})
    return doc(strokes)


SMALL = {
    # Numbers JSON has no word for, written every way a parser might take them.
    "nan-literal.json": ('{"strokes":[{"points":[[NaN,1],[2,3]]}]}', "refused"),
    "nan-lowercase.json": ('{"strokes":[{"points":[[nan,1],[2,3]]}]}', "refused"),
    "infinity-literal.json": ('{"strokes":[{"points":[[Infinity,1],[2,3]]}]}', "refused"),
    "minus-infinity.json": ('{"strokes":[{"points":[[400,545],[-Infinity,3]]}]}', "refused"),
    "inf-short.json": ('{"strokes":[{"points":[[inf,1],[2,3]]}]}', "refused"),
    "nan-as-string.json": ('{"strokes":[{"points":[["NaN",1],[2,3]]}]}', "refused"),
    "overflow-1e400.json": ('{"strokes":[{"points":[[400,545],[1e400,3]]}]}', "refused"),
    "overflow-f32.json": ('{"strokes":[{"points":[[400,545],[1e39,3]]}]}', "refused"),
    "nan-in-setting.json": ('{"settings":{"taper":NaN},"strokes":[{"points":[[400,545],[400,100]]}]}', "refused"),
    "nan-in-camera.json": ('{"camera":{"yaw":0,"pitch":0,"distance":NaN,"target":[0,2,0],"fov_y":40,"viewport":[800,600]},'
                           '"strokes":[{"points":[[400,545],[400,100]]}]}', "refused"),
    # Huge and tiny coordinates.
    "far-off-canvas.json": ('{"strokes":[{"points":[[400,545],[402,-90000000]]},{"points":[[401,380],[90000000,320]]}]}', "refused"),
    "huge-coordinates.json": (doc([{"points": [[400, 545], [1e30, -1e30]]}]), "built"),
    "tiny-coordinates.json": (doc([{"points": [[1e-40, 1e-40], [2e-40, -3e-40], [1e-45, 0]]}]), "refused"),
    "tiny-stroke.json": (doc([{"points": [[400, 545], [400.0001, 544.9999]]}]), "refused"),
    "one-point-strokes.json": (doc([{"points": [[400, 545]]}, {"points": [[410, 300]]}]), "refused"),
    "repeated-point.json": (doc([{"points": [[400, 545]] * 1000}]), "refused"),
    "huge-canvas.json": (json.dumps({"canvas": [1e30, 1e30], "strokes": [{"points": TRUNK}]}), "refused"),
    "zero-canvas.json": (json.dumps({"canvas": [0, 0], "strokes": [{"points": TRUNK}]}), "refused"),
    "camera-inside-out.json": (json.dumps({"camera": {"yaw": 1e20, "pitch": 89.999, "distance": 1e-30, "target": [1e20, 0, 0],
                                                      "fov_y": 179.9, "viewport": [1, 1]}, "strokes": [{"points": TRUNK}]}), "refused"),
    # Wrong shapes and types.
    "empty-file.json": ("", "refused"),
    "empty-object.json": ("{}", "refused"),
    "no-strokes.json": ('{"strokes":[]}', "refused"),
    "strokes-a-string.json": ('{"strokes":"many"}', "refused"),
    "points-an-object.json": ('{"strokes":[{"points":{"x":1,"y":2}}]}', "refused"),
    "point-of-three.json": ('{"strokes":[{"points":[[1,2,3],[4,5,6]]}]}', "refused"),
    "unknown-tool.json": ('{"strokes":[{"tool":"chainsaw","points":[[400,545],[400,100]]}]}', "refused"),
    "seed-negative.json": ('{"seed":-1,"strokes":[{"points":[[400,545],[400,100]]}]}', "refused"),
    "seed-huge.json": ('{"seed":1e30,"strokes":[{"points":[[400,545],[400,100]]}]}', "refused"),
    "version-99.json": ('{"version":99,"strokes":[{"points":[[400,545],[400,100]]}]}', "refused"),
    "format-svg.json": ('{"format":"svg","strokes":[{"points":[[400,545],[400,100]]}]}', "refused"),
    "trailing-garbage.json": ('{"strokes":[{"points":[[400,545],[400,100]]}]} and more', "refused"),
    "bom.json": ("\ufeff" + doc([{"points": TRUNK}]), "built"),
    # A browser hands a page a file's text decoded, invalid bytes replaced: it opens there.
    "not-utf8.json": (b'{"strokes":[{"points":[[400,545],[400,100]]}],"name":"\xff\xfe"}', {"cli": "refused", "wasm": "built"}),
    "duplicate-keys.json": ('{"strokes":[],"strokes":[{"points":[[400,545],[400,100]]}]}', "refused"),
    "pressure-mismatch.json": (doc([{"points": TRUNK, "pressure": [0.5]}]), "refused"),
    "pressure-out-of-range.json": (doc([{"points": TRUNK, "pressure": [1e9, -5, 2]}]), "refused"),
    "nested-1000.json": ('{"strokes":' + "[" * 1000 + "]" * 1000 + "}", "refused"),
    "nested-ignored-200.json": ('{"strokes":[{"points":[[400,545],[400,100]]}],"note":' + "[" * 200 + "]" * 200 + "}", "built"),
    # Every density at its maximum, and settings at their edges.
    "every-density-max.json": (oak_with(leaf_density=500, leaf_cluster=12, leaf_orders=16, detail=4, radial_segments=32,
                                        twigs={"density": 40, "orders": 3, "length_ratio": 1}), "refused"),
    "leaves-max-density.json": (oak_with(leaf_density=500, leaf_cluster=12, leaf_orders=16), "built"),
    "detail-max.json": (oak_with(detail=4, radial_segments=32), "built"),
    "taper-negative.json": (oak_with(taper=-1), "refused"),
    "leaf-size-huge.json": (oak_with(leaf_size=1e9), "refused"),
    # L-system brush strokes that run away.
    "brush-runaway-rules.json": (doc([{"points": TRUNK}, {"tool": "lsystem", "lsystem": "n = 40\nω : A\np1 : A → F[+A][-A]A",
                                                          "points": [[400, 450], [300, 100]]}]), "built"),
    "brush-steps-1e9.json": (doc([{"points": TRUNK}, {"tool": "lsystem", "lsystem": "bush", "params": {"n": 1e9},
                                                      "points": [[400, 450], [300, 100]]}]), "refused"),
    "brush-internode-tiny.json": (doc([{"points": TRUNK}, {"tool": "lsystem", "lsystem": "ternary", "params": {"internode": 1e-9},
                                                           "points": [[400, 450], [300, 100]]}]), "refused"),
    "brush-unknown-preset.json": (doc([{"points": TRUNK}, {"tool": "lsystem", "lsystem": "baobab",
                                                           "points": [[400, 450], [300, 100]]}]), "refused"),
    "brush-rules-too-long.json": (doc([{"points": TRUNK}, {"tool": "lsystem", "lsystem": "ω : A\np1 : A → F" + "F" * 70000,
                                                           "points": [[400, 450], [300, 100]]}]), "refused"),
    "brush-divide-by-zero.json": (doc([{"points": TRUNK}, {"tool": "lsystem", "lsystem": "n = 6\nω : A(1)\np1 : A(x) → F(x/0)[+A(x*x)]A(x-x)",
                                                           "points": [[400, 450], [300, 100]]}]), "refused"),
    # Brackets that never close: every branch nests in the one before, so the brush's
    # guide path runs through tens of thousands of branches.
    "brush-unclosed-brackets.json": (doc([{"points": TRUNK}, {"tool": "lsystem", "lsystem": "n = 40\nω : A\np1 : A → F[+B][-A B A",
                                                              "points": [[800, 450], [300, 100]]}]), "built"),
    "bush-300-short.json": (bushes(300, 120), "built"),
    "bush-300-long.json": (bushes(300, 200), "refused"),
    # Operations: deep chains, on each other, on nothing.
    "multiply-chain-1000.json": (json.dumps(dict(OAK, operations=[
        {"op": "multiply" if i % 2 else "propagate", "example": 1, "jitter": 0.3} for i in range(1000)])), "built"),
    "operations-too-many.json": (json.dumps(dict(OAK, operations=[{"op": "multiply", "example": 1}] * 1001)), "refused"),
    "operation-on-nothing.json": (json.dumps(dict(OAK, operations=[{"op": "multiply", "example": 999}])), "refused"),
}

LSYSTEMS = {
    "runaway.ls": ("n = 100\nω : A\np1 : A → AA\n", "refused"),
    "deep-brackets.ls": ("n = 6\nω : A\np1 : A → " + "[" * 200 + "FA" + "]" * 200 + "\n", "built"),
    "unbalanced.ls": ("n = 3\nω : A\np1 : A → F]]]A[\n", "refused"),
    "exploding-parameters.ls": ("n = 12\nω : A(2)\np1 : A(x) → F(x)A(x*x)\n", "refused"),
    "empty.ls": ("", "refused"),
    "not-an-lsystem.ls": ("\x00\x01\x02 hello", "refused"),
}


def large():
    """The large cases: (name, writer, expectation)."""
    def many_strokes(f):
        strokes = [{"points": TRUNK}]
        for i in range(99_999):  # ten times the most a document may hold
            x = 100 + (i % 600)
            y = 100 + (i // 600) * 3 % 440
            strokes.append({"points": [[x, y], [x + 3, y - 4]]})
        f.write(doc(strokes))

    def two_million_points(f):
        n = 2_000_000
        f.write('{"strokes":[{"points":[')
        f.write(",".join(f"[{400 + 20 * math.sin(i / 100000):.2f},{545 - 430 * i / n:.4f}]" for i in range(n)))
        f.write("]}]}")

    def too_many_points(f):
        f.write('{"strokes":[{"points":[')
        f.write(",".join(f"[400,{545 - i * 0.0002:.4f}]" for i in range(2_000_001)))
        f.write("]}]}")

    def one_over_the_strokes(f):
        f.write(doc([{"points": TRUNK}] + [{"points": [[100 + i % 600, 300], [103 + i % 600, 296]]} for i in range(10_000)]))

    def string_100mb(f):
        f.write('{"strokes":[{"points":[[400,545],[400,100]]}],"note":"')
        f.write("a" * 100_000_000)
        f.write('"}')

    def nested_deep(f):
        # In a field the reader ignores, so that only the nesting can refuse it.
        f.write('{"strokes":[{"points":[[400,545],[400,100]]}],"note":' + "[" * 1_000_000 + "]" * 1_000_000 + "}")

    return [
        ("strokes-100k.json", many_strokes, "refused"),
        ("strokes-10001.json", one_over_the_strokes, "refused"),
        ("points-2m.json", two_million_points, "built"),
        ("points-over-2m.json", too_many_points, "refused"),
        ("string-100mb.json", string_100mb, "built"),
        ("nested-1m.json", nested_deep, "built"),
    ]


def main():
    if len(sys.argv) > 1:
        out = sys.argv[1]
        os.makedirs(out, exist_ok=True)
        expect = {}
        for name, write, outcome in large():
            with open(os.path.join(out, name), "w") as f:
                write(f)
            expect[name] = outcome
        with open(os.path.join(out, "expect.json"), "w") as f:
            json.dump(expect, f, indent=1, sort_keys=True)
        return
    expect = {}
    for name, (text, outcome) in {**SMALL, **LSYSTEMS}.items():
        data = text if isinstance(text, bytes) else text.encode("utf-8")
        with open(os.path.join(HERE, name), "wb") as f:
            f.write(data)
        expect[name] = outcome
    with open(os.path.join(HERE, "expect.json"), "w") as f:
        json.dump(expect, f, indent=1, sort_keys=True)
        f.write("\n")


if __name__ == "__main__":
    main()
