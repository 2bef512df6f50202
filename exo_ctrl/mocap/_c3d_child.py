"""Parse one C3D file with ezc3d in a child process and write its arrays to an .npz file.

Run as a script (``python _c3d_child.py IN.c3d OUT.npz``) by
:func:`exo_ctrl.mocap.readers.read_c3d`, never imported by the package: a malformed file
can crash ezc3d's C++ code (a segmentation fault), and in a child process that ends
only the child. Imports nothing of exo_ctrl (fast start), caps its own memory, writes
plain arrays (no pickle), exits 1 with one line on stderr when ezc3d raises.
"""

import sys

#: Address-space cap of the child [bytes]: a header claiming a huge point count fails
#: here instead of exhausting the machine.
MEMORY_LIMIT = 4 << 30


def main(argv: list) -> int:
    try:
        import resource

        resource.setrlimit(resource.RLIMIT_AS, (MEMORY_LIMIT, MEMORY_LIMIT))
    except (ImportError, ValueError, OSError):
        pass
    import ezc3d
    import numpy as np

    src, out = argv[1], argv[2]
    try:
        c3d = ezc3d.c3d(src)
        point = c3d["parameters"].get("POINT", {})

        def values(key: str) -> list:
            return list(point.get(key, {}).get("value", []))

        pts = np.asarray(c3d["data"]["points"], dtype=np.float64)
        meta = c3d["data"].get("meta_points", {})
        res = meta.get("residuals") if isinstance(meta, dict) else None
        arrays = {
            "points": pts,
            "residuals": (np.asarray(res, dtype=np.float64) if res is not None
                          else np.zeros((0,))),
            "labels": np.array([str(x) for x in values("LABELS")], dtype=str),
            "units": np.array([str(x) for x in values("UNITS")], dtype=str),
            "rate": np.array([float(x) for x in np.ravel(values("RATE"))], dtype=np.float64),
            "data_start": np.array([int(x) for x in np.ravel(values("DATA_START"))],
                                   dtype=np.int64),
            "scale": np.array([float(x) for x in np.ravel(values("SCALE"))], dtype=np.float64),
        }
    except Exception as err:  # noqa: BLE001 - any parser failure becomes one line for the parent
        print(f"{type(err).__name__}: {err}".replace("\n", " ")[:300], file=sys.stderr)
        return 1
    np.savez(out, **arrays)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv))
