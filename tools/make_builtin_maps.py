"""Regenerate the built-in maps A–E (demo_rl/maps/builtin/*.json). Run: python tools/make_builtin_maps.py"""

from __future__ import annotations

import json
import math
from pathlib import Path

OUT = Path(__file__).resolve().parent.parent / "demo_rl" / "maps" / "builtin"


def rect(x0: float, y0: float, x1: float, y1: float) -> list[list[float]]:
    return [[x0, y0], [x1, y0], [x1, y1], [x0, y1]]


def ngon(cx: float, cy: float, r: float, k: int, phase: float = 0.0) -> list[list[float]]:
    return [
        [
            round(cx + r * math.cos(phase + 2 * math.pi * i / k), 3),
            round(cy + r * math.sin(phase + 2 * math.pi * i / k), 3),
        ]
        for i in range(k)
    ]


def star(cx: float, cy: float, r_out: float, r_in: float, k: int, phase: float = 0.0) -> list[list[float]]:
    pts = []
    for i in range(2 * k):
        r = r_out if i % 2 == 0 else r_in
        a = phase + math.pi * i / k
        pts.append([round(cx + r * math.cos(a), 3), round(cy + r * math.sin(a), 3)])
    return pts


MAPS = {
    "A": {
        "name": "A",
        "description": "Long straights: a three-lane serpentine with a few pillars (validation).",
        "size": [110, 60],
        "start": {"x": 8, "y": 9, "heading": 0.0},
        "goal": {"x": 100, "y": 51},
        "obstacles": [
            rect(0, 18, 86, 21),
            rect(24, 39, 110, 42),
            ngon(45, 9, 2.0, 6),
            ngon(70, 30, 2.2, 5, 0.3),
            ngon(55, 51, 2.0, 6, 0.2),
        ],
    },
    "B": {
        "name": "B",
        "description": "Narrow corridors: a switch-back maze of 7 m lanes (validation).",
        "size": [62, 72],
        "start": {"x": 4.5, "y": 6, "heading": 1.5707963},
        "goal": {"x": 57.5, "y": 66},
        "obstacles": [
            rect(8.4, 0, 9.6, 63),
            rect(17.0, 9, 18.2, 72),
            rect(25.6, 0, 26.8, 63),
            rect(34.2, 9, 35.4, 72),
            rect(42.8, 0, 44.0, 63),
            rect(51.4, 9, 52.6, 72),
        ],
    },
    "C": {
        "name": "C",
        "description": "Tight curves: a short slalom through staggered walls (validation).",
        "size": [44, 40],
        "start": {"x": 4, "y": 20, "heading": 0.0},
        "goal": {"x": 40, "y": 20},
        "obstacles": [
            rect(11, 0, 13, 25),
            rect(21, 15, 23, 40),
            rect(31, 0, 33, 25),
        ],
    },
    "D": {
        "name": "D",
        "description": (
            "Complex shapes: concave U, L and star obstacles; the goal sits inside a C-shaped pocket (test)."
        ),
        "size": [90, 70],
        "start": {"x": 6, "y": 6, "heading": 0.7853982},
        "goal": {"x": 51, "y": 50},
        "obstacles": [
            [[20, 10], [34, 10], [34, 24], [30, 24], [30, 14], [24, 14], [24, 24], [20, 24]],
            [[10, 32], [26, 32], [26, 36], [14, 36], [14, 52], [10, 52]],
            star(48, 22, 8, 3.5, 5, 0.3),
            [[40, 40], [58, 40], [58, 44], [44, 44], [44, 56], [58, 56], [58, 60], [40, 60]],
            [[66, 10], [80, 14], [76, 18], [84, 30], [70, 26], [64, 20]],
            [[66, 44], [74, 42], [72, 50], [68, 66], [64, 56]],
            ngon(30, 62, 3, 7),
            ngon(84, 44, 2.5, 5, 0.5),
        ],
    },
    "E": {
        "name": "E",
        "description": "Mixed: corridors, a 6 m gap, scattered blocks and blobs (test).",
        "size": [100, 80],
        "start": {"x": 6, "y": 74, "heading": 0.0},
        "goal": {"x": 94, "y": 6},
        "obstacles": [
            rect(0, 60, 40, 63),
            rect(46, 60, 76, 63),
            rect(20, 40, 100, 43),
            rect(0, 20, 60, 23),
            rect(66, 20, 86, 23),
            ngon(30, 50, 3, 6),
            ngon(60, 52, 2.5, 5, 0.4),
            ngon(85, 70, 3.5, 7),
            star(40, 10, 5, 2.2, 4, 0.2),
            rect(70, 4, 76, 14),
            [[10, 28], [16, 28], [16, 34], [13, 31], [10, 34]],
            ngon(80, 32, 2.5, 6),
        ],
    },
}


def main() -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    for key, data in MAPS.items():
        (OUT / f"{key}.json").write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")
        print("wrote", OUT / f"{key}.json")


if __name__ == "__main__":
    main()
