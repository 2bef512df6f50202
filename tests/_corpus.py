"""A corpus of malformed files, generated from valid ones: Vicon CSV, C3D, URDF, estimator JSON.

:func:`build` writes every file into a folder and returns ``(path, kind, expect)`` rows:
``kind`` picks the reader (csv, c3d, urdf, json) and ``expect`` is "error" (the reader
must raise its ExoCtrlError) or "any" (a mutation that may still be a valid file, e.g. a
flipped byte inside a coordinate: it must load or raise, never crash or hang). Seeded,
so every run builds the same corpus; ``scale`` multiplies the random mutations.
"""

from __future__ import annotations

import json
import os
import pickle
import random
import re
from pathlib import Path

import numpy as np

import exo_ctrl

Row = tuple[Path, str, str]


def valid_csv(n_frames: int = 30) -> str:
    """A small Vicon Nexus trajectories CSV: three markers in millimetres."""
    rng = np.random.default_rng(1)
    lines = ["Trajectories", "100", ",,S:RSHO,,,S:RELB,,,S:RWRA,,",
             "Frame,Sub Frame," + ",".join(["X", "Y", "Z"] * 3),
             ",," + ",".join(["mm"] * 9)]
    base = np.array([0.0, 0.0, 0.0, 0.0, 0.0, -300.0, 250.0, 0.0, -300.0])
    for k in range(n_frames):
        row = base + rng.normal(0.0, 1.0, 9)
        lines.append(f"{k + 1},0," + ",".join(f"{x:.3f}" for x in row))
    return "\n".join(lines) + "\n"


def valid_c3d(path: Path, n_frames: int = 200) -> None:
    """A small C3D file written by ezc3d: three markers in millimetres at 100 Hz."""
    import ezc3d

    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [100]
    c["parameters"]["POINT"]["LABELS"]["value"] = ("S:A", "S:B", "S:C")
    c["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    pts = np.ones((4, 3, n_frames))
    pts[:3] = np.random.default_rng(2).normal(0.0, 100.0, (3, 3, n_frames))
    c["data"]["points"] = pts
    c.write(str(path))


def _csv_rows(folder: Path, rng: random.Random, scale: int) -> list[Row]:
    good = valid_csv()
    lines = good.splitlines()
    rows: list[Row] = []

    def put(name: str, text: str | bytes, expect: str = "error") -> None:
        p = folder / f"csv_{name}.csv"
        if isinstance(text, bytes):
            p.write_bytes(text)
        else:
            p.write_text(text, encoding="utf-8")
        rows.append((p, "csv", expect))

    def with_cell(row: int, col: int, value: str) -> str:
        out = list(lines)
        cells = out[row].split(",")
        cells[col] = value
        out[row] = ",".join(cells)
        return "\n".join(out) + "\n"

    for cell in ("inf", "-inf", "nan", "1e400", "abc", "0x10", "1e7000"):
        put(f"cell_{cell}", with_cell(7, 3, cell))
    put("frame_inf", with_cell(8, 0, "inf"))
    put("frame_empty", with_cell(8, 0, ""))
    put("frame_fraction", with_cell(8, 0, "3.5"))
    data = lines[5:]
    put("frames_reversed", "\n".join(lines[:5] + data[::-1]) + "\n")
    put("frame_duplicated", "\n".join(lines[:5] + data[:3] + [data[2]] + data[3:]) + "\n")
    put("unit_unknown", "\n".join(lines[:4] + [lines[4].replace("mm", "furlong")] + data))
    put("units_mixed", "\n".join(lines[:4] + [lines[4].replace("mm", "m", 1)] + data))
    put("units_missing", "\n".join(lines[:4] + [",," + "," * 8] + data))
    put("empty", "")
    put("header_only", "\n".join(lines[:5]) + "\n")
    put("not_trajectories", good.replace("Trajectories", "Devices", 1))
    put("rate_zero", good.replace("\n100\n", "\n0\n", 1))
    put("rate_nan", good.replace("\n100\n", "\nnan\n", 1))
    put("no_labels", "\n".join(lines[:2] + [",,,,,,,,,,"] + lines[3:]) + "\n")
    put("bad_header", "\n".join(lines[:3] + ["Frame,Sub Frame,X,Y"] + lines[4:]) + "\n")
    put("utf16", good.encode("utf-16"))
    put("binary", bytes(rng.randrange(256) for _ in range(4096)))
    put("position_huge", with_cell(9, 4, "1e12"))
    for k in range(8 * scale):  # truncated mid-row: a row of the wrong length
        cut = rng.randrange(len(lines[4]) + 20, len(good) - 5)
        put(f"truncated_{k}", good[:cut], "any")  # a cut at a row end is a shorter file
    for k in range(20 * scale):  # random byte flips anywhere
        b = bytearray(good.encode())
        for _ in range(rng.randrange(1, 6)):
            b[rng.randrange(len(b))] = rng.randrange(256)
        put(f"flip_{k}", bytes(b), "any")
    return rows


def _c3d_rows(folder: Path, rng: random.Random, scale: int, data_dir: Path | None) -> list[Row]:
    src = folder / "c3d_valid.c3d"
    valid_c3d(src)
    good = src.read_bytes()
    rows: list[Row] = [(src, "c3d", "ok")]

    def put(name: str, blob: bytes, expect: str = "error") -> None:
        p = folder / f"c3d_{name}.c3d"
        p.write_bytes(blob)
        rows.append((p, "c3d", expect))

    put("empty", b"")
    put("header_only", good[:512])
    put("cut_2k", good[:2048])
    put("cut_end", good[:-600])  # data ends within the last 512 bytes of padding + 88
    put("binary", bytes(rng.randrange(256) for _ in range(3000)))
    zero_frames = bytearray(good)
    zero_frames[6:10] = b"\x00\x00\x00\x00"  # header first/last frame words
    put("header_frames_zero", bytes(zero_frames), "any")
    for k in range(6 * scale):
        b = bytearray(good)
        for _ in range(rng.randrange(1, 4)):
            b[rng.randrange(len(b))] = rng.randrange(256)
        put(f"flip_{k}", bytes(b), "any")
    real = None if data_dir is None else data_dir / "ktk" / "kinematics_tennis_serve.c3d"
    if real is not None and real.is_file():
        b = bytearray(real.read_bytes())
        b[650] = 0x81  # crashed ezc3d (segmentation fault) before the child process
        put("tennis_byte650", bytes(b))
        put("tennis_cut_2k", bytes(real.read_bytes()[:2048]))
    return rows


def _urdf_rows(folder: Path, rng: random.Random, scale: int) -> list[Row]:
    good = exo_ctrl.arm.embedded_urdf_path().read_text()
    rows: list[Row] = []

    def put(name: str, text: str | bytes, expect: str = "error") -> None:
        p = folder / f"urdf_{name}.urdf"
        if isinstance(text, bytes):
            p.write_bytes(text)
        else:
            p.write_text(text, encoding="utf-8")
        rows.append((p, "urdf", expect))

    def sub(pattern: str, repl: str) -> str:
        out, n = re.subn(pattern, repl, good, count=1)
        assert n == 1, pattern
        return out

    for value in ("-3", "nan", "inf", "abc", ""):
        put(f"mass_{value or 'empty'}", sub(r'<mass value="[^"]*"', f'<mass value="{value}"'))
    put("ixx_nan", sub(r'ixx="[^"]*"', 'ixx="nan"'))
    put("izz_triangle", sub(r'izz="[^"]*"', 'izz="50"'))
    put("ixy_not_pd", sub(r'ixy="[^"]*"', 'ixy="1"'))
    put("ixx_negative", sub(r'ixx="[^"]*"', 'ixx="-0.01"'))
    put("no_mass", sub(r'<mass value="[^"]*"\s*/>', ""))
    for attr, value in (("velocity", "0"), ("velocity", "-1"), ("effort", "0"),
                        ("effort", "nan"), ("lower", "nan"), ("upper", "inf")):
        put(f"{attr}_{value}", sub(rf'{attr}="[^"]*"', f'{attr}="{value}"'))
    put("damping_negative", sub(r'damping="[^"]*"', 'damping="-1"'))
    put("root_tag", good.replace("<robot", "<robo", 1).replace("</robot>", "</robo>"))
    put("empty", "")
    put("binary", bytes(rng.randrange(256) for _ in range(2000)))
    put("utf16", good.encode("utf-16"))
    put("deep", "<robot name='x'>" + "<a>" * 100_000 + "</a>" * 100_000 + "</robot>")
    put("entities", '<?xml version="1.0"?><!DOCTYPE r [<!ENTITY a "aaaaaaaaaa">'
        + "".join(f'<!ENTITY {c} "&{p};&{p};&{p};&{p};&{p};&{p};&{p};&{p};&{p};&{p};">'
                  for p, c in zip("abcdefgh", "bcdefghi", strict=True))
        + "]><robot name='x'>&i;</robot>")
    put("no_joints", "<robot name='x'><link name='a'/></robot>")
    for k in range(8 * scale):
        put(f"truncated_{k}", good[:rng.randrange(10, len(good) - 20)])
    return rows


def _json_rows(folder: Path, rng: random.Random, scale: int) -> list[Row]:
    est = exo_ctrl.SwivelEstimator(exo_ctrl.HeadTarget(y=-0.12, z=0.30), None, 0.30, 0.28)
    d = est.to_dict()
    good = json.dumps(d, indent=2)
    rows: list[Row] = []

    def put(name: str, text: str | bytes, expect: str = "error") -> None:
        p = folder / f"json_{name}.json"
        if isinstance(text, bytes):
            p.write_bytes(text)
        else:
            p.write_text(text, encoding="utf-8")
        rows.append((p, "json", expect))

    def changed(path: tuple[str, ...], value: object) -> str:
        x = json.loads(good)
        node = x
        for k in path[:-1]:
            node = node[k]
        node[path[-1]] = value
        return json.dumps(x)

    put("pickle", pickle.dumps(d))
    put("utf16", good.encode("utf-16"))
    put("deep", "[" * 100_000 + "]" * 100_000)
    put("deep_object", '{"a":' * 50 + "1" + "}" * 50)
    put("nan_literal", good.replace("0.3,", "NaN,", 1))
    put("infinity_literal", good.replace("0.3,", "Infinity,", 1))
    put("huge_int", good.replace("0.3,", "1" + "0" * 5000 + ",", 1))
    put("duplicate_key", good.replace('"side": "right",', '"side": "right", "side": "left",', 1))
    put("head_y_1e300", changed(("head_target", "y"), 1e300))
    put("head_z_string", changed(("head_target", "z"), "0.3"))
    put("length_negative", changed(("upper_arm_length", ), -0.3))
    put("length_huge", changed(("forearm_length", ), 272.0))
    put("length_bool", changed(("forearm_length", ), True))
    put("down_zero", changed(("down", ), [0, 0, 0]))
    put("down_short", changed(("down", ), [0, 0]))
    put("side_bad", changed(("side", ), "middle"))
    put("version_bad", changed(("version", ), 99))
    put("rotation_bad", changed(("head_target", "R_world_chest"), [[2, 0, 0], [0, 1, 0],
                                                                    [0, 0, 1]]))
    put("orientation_list", changed(("orientation", ), [1, 2, 3]))
    put("top_list", "[1, 2, 3]")
    put("empty", "")
    put("binary", bytes(rng.randrange(256) for _ in range(500)))
    put("too_big", " " * (2 << 20) + good)
    for k in range(8 * scale):
        put(f"truncated_{k}", good[:rng.randrange(1, len(good) - 2)])
    return rows


def build(folder: Path, *, scale: int = 1, data_dir: Path | None = None) -> list[Row]:
    """Write the corpus into ``folder``; returns (path, kind, expect) for every file."""
    rng = random.Random(15)
    folder.mkdir(parents=True, exist_ok=True)
    rows = (_csv_rows(folder, rng, scale) + _c3d_rows(folder, rng, scale, data_dir)
            + _urdf_rows(folder, rng, scale) + _json_rows(folder, rng, scale))
    specials = folder / "special"
    specials.mkdir(exist_ok=True)
    for kind, ext in (("csv", "csv"), ("c3d", "c3d"), ("urdf", "urdf"), ("json", "json")):
        d = specials / f"folder.{ext}"
        d.mkdir(exist_ok=True)
        rows.append((d, kind, "error"))
        fifo = specials / f"fifo.{ext}"
        if hasattr(os, "mkfifo"):
            if not fifo.exists():
                os.mkfifo(fifo)
            rows.append((fifo, kind, "error"))
        rows.append((Path("/dev/zero"), kind, "error"))
        rows.append((specials / f"missing.{ext}", kind, "error"))
    return rows
