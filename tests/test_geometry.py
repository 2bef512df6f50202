"""Tests of exo_ctrl.geometry (the one wrap, atan2, swivel frame and gradient) and of the
compiled code's on-disk cache (exo_ctrl._jit)."""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import exo_ctrl
from exo_ctrl import geometry
from exo_ctrl.control.command import wrap_angle as control_wrap
from exo_ctrl.estimation.estimator import wrap_angle as estimation_wrap

ROOT = Path(__file__).resolve().parent.parent
PI = math.pi


def test_one_wrap_convention_at_plus_minus_pi():
    """Every wrap of the package maps +pi and -pi to +pi: (-pi, pi] everywhere."""
    for x in (PI, -PI, 3 * PI, -3 * PI):
        assert geometry.wrap(x) == PI
        assert geometry.wrap_angle(x) == PI
        assert control_wrap(x) == PI
        assert float(estimation_wrap(np.array(x))) == PI
    arr = geometry.wrap_angle(np.array([PI, -PI, 0.0, -0.5, 7.0]))
    assert arr.tolist()[:4] == [PI, PI, 0.0, -0.5]
    assert arr[4] == pytest.approx(7.0 - 2 * PI, abs=1e-15)
    # about a centre: (mid - pi, mid + pi], values inside untouched
    assert geometry.wrap_about(0.3 - PI, 0.3) == pytest.approx(0.3 + PI, abs=1e-15)
    assert geometry.wrap_about(0.3 + PI, 0.3) == 0.3 + PI
    assert geometry.wrap_about(1.234, 0.3) == 1.234


def test_wrap_agrees_with_the_remainder_definition(rng):
    """wrap(x) = x - 2 pi k lies in (-pi, pi] and differs from x by a multiple of 2 pi."""
    x = rng.uniform(-50.0, 50.0, 20000)
    y = geometry.wrap_angle(x)
    assert np.all((y > -PI) & (y <= PI))
    k = (x - y) / (2 * PI)
    assert np.abs(k - np.round(k)).max() < 1e-12
    assert all(geometry.wrap(float(a)) == pytest.approx(float(b), abs=1e-14)
               for a, b in zip(x[:500], y[:500], strict=True))


def test_atan2_matches_libm(rng):
    """The compiled branch-free atan2 is within 3 ulp of math.atan2, signed zeros included."""
    y = rng.standard_normal(20000) * 10.0 ** rng.uniform(-8, 8, 20000)
    x = rng.standard_normal(20000) * 10.0 ** rng.uniform(-8, 8, 20000)
    for a, b in zip(y, x, strict=True):
        ref = math.atan2(a, b)
        assert abs(geometry.atan2(a, b) - ref) <= 3 * math.ulp(ref)
    for a, b in ((0.0, 1.0), (0.0, -1.0), (-0.0, -1.0), (-0.0, 1.0), (1.0, 0.0), (-1.0, 0.0),
                 (0.0, 0.0), (0.0, -0.0), (-0.0, -0.0), (1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)):
        ref = math.atan2(a, b)
        assert abs(geometry.atan2(a, b) - ref) <= math.ulp(ref), (a, b)
        assert math.copysign(1.0, geometry.atan2(a, b)) == math.copysign(1.0, ref)


def test_swivel_frame_is_orthonormal_with_its_fallbacks():
    """n, u, v are orthonormal, u is down projected; n along down and D = 0 take fallbacks."""
    S, a = (0.0, 0.0, 0.0), (0.0, 0.0, -1.0)
    n, u, v, D, _an, _bn, flags = geometry.swivel_frame(S, (0.3, -0.1, -0.2), a)
    F = np.array([n, u, v])
    assert np.abs(F @ F.T - np.eye(3)).max() < 1e-15 and flags == 0
    assert np.dot(u, a) > 0 and pytest.approx(math.sqrt(0.14)) == D
    n, u, v, D, _an, _bn, flags = geometry.swivel_frame(S, (0.0, 0.0, -0.5), a)
    assert flags & geometry.AXIS_ALONG_DOWN and u == pytest.approx((1.0, 0.0, 0.0))
    n, u, v, D, _an, _bn, flags = geometry.swivel_frame(S, S, a)
    assert flags & geometry.WRIST_AT_SHOULDER and n == a


def test_swivel_gradient_matches_finite_differences(rng):
    """d(phi)/dE and d(phi)/dW of geometry.swivel_gradient equal central differences."""
    a = (0.0, 0.0, -1.0)
    S = (0.0, 0.0, 0.0)
    h = 1e-6
    for _ in range(50):
        E = tuple(rng.normal(size=3) * 0.3)
        W = tuple(rng.normal(size=3) * 0.4)
        phi, r, tE, tW, ok = geometry.swivel_gradient(S, E, W, a)
        assert ok

        def phi_at(E_, W_):
            return geometry.swivel_point(S, tuple(E_), tuple(W_), a)[0]

        for j in range(3):
            d = np.zeros(3)
            d[j] = h
            dE = geometry.wrap(phi_at(np.add(E, d), W) - phi_at(np.subtract(E, d), W)) / (2 * h)
            dW = geometry.wrap(phi_at(E, np.add(W, d)) - phi_at(E, np.subtract(W, d))) / (2 * h)
            assert tE[j] / r == pytest.approx(dE, rel=1e-5, abs=1e-5)
            assert tW[j] / r == pytest.approx(dW, rel=1e-5, abs=1e-5)


_PROBE = ("import json, sys; from exo_ctrl import geometry; geometry.wrap(4.0); "
          "s = geometry.wrap.stats; print(json.dumps([s.cache_hits.get(k, 0) for k in "
          "geometry.wrap.overloads] + [sum(s.cache_misses.values())]))")


def _probe(pkg_root: Path, env_extra: dict[str, str]) -> list[int]:
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env.update(env_extra)
    env["PYTHONPATH"] = str(pkg_root)
    out = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True,
                         text=True, check=True, cwd=pkg_root)
    return [int(x) for x in out.stdout.strip().splitlines()[-1].strip("[]").split(",")]


def _copy_package(tmp_path: Path) -> Path:
    root = tmp_path / "site"
    shutil.copytree(ROOT / "exo_ctrl", root / "exo_ctrl",
                    ignore=shutil.ignore_patterns("__pycache__"))
    return root


def _cache_files(folder: Path) -> list[Path]:
    return [p for p in folder.rglob("*") if p.suffix in (".nbi", ".nbc")]


def test_compiled_code_is_cached_where_numba_cache_dir_points(tmp_path):
    """A fresh process compiles into NUMBA_CACHE_DIR; the next one loads from it, not the source."""
    site = _copy_package(tmp_path)
    cache = tmp_path / "cache"
    first = _probe(site, {"NUMBA_CACHE_DIR": str(cache)})
    assert first[-1] >= 1  # compiled (a cache miss)
    assert _cache_files(cache) and not _cache_files(site)
    second = _probe(site, {"NUMBA_CACHE_DIR": str(cache)})
    assert second[0] >= 1 and second[-1] == 0  # loaded from the cache, nothing compiled


def test_read_only_install_caches_in_the_user_cache_dir(tmp_path):
    """With the package's cache folder unwritable, numba caches under the user's cache folder.

    The package copy is made read-only; where the user can write there anyway (root), its
    ``__pycache__`` is made a plain file instead, which no user can create a folder in.
    """
    site = _copy_package(tmp_path)
    pkg = site / "exo_ctrl"
    for p in [site, *site.rglob("*")]:
        p.chmod(p.stat().st_mode & ~0o222)
    try:
        try:
            (pkg / "probe").mkdir()
        except OSError:
            pass
        else:  # root: permissions do not bind
            (pkg / "probe").rmdir()
            pkg.chmod(pkg.stat().st_mode | 0o200)
            (pkg / "__pycache__").write_text("not a folder")
            pkg.chmod(pkg.stat().st_mode & ~0o222)
        user = tmp_path / "xdg"
        env = {"XDG_CACHE_HOME": str(user), "HOME": str(tmp_path / "home")}
        first = _probe(site, env)
        assert first[-1] >= 1 and _cache_files(user) and not _cache_files(site)
        second = _probe(site, env)
        assert second[0] >= 1 and second[-1] == 0
    finally:
        for p in [site, *site.rglob("*")]:
            p.chmod(p.stat().st_mode | 0o200)


def test_importing_exo_ctrl_compiles_nothing():
    """import exo_ctrl defines the kernels but compiles none of them (compile on first use)."""
    code = ("import exo_ctrl, exo_ctrl.geometry as g, exo_ctrl.ik._kernel as k; "
            "print(len(g.wrap.overloads) + len(k.solve_one.overloads))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert out.stdout.strip() == "0"
    assert exo_ctrl.__name__ == "exo_ctrl"


def _carried(S, E0, W0, W_dot, t, a):
    """Swivel at time t of the elbow E0 carried with the axis by the smallest rotation."""
    W = W0 + t * W_dot
    n0, n1 = (W0 - S) / np.linalg.norm(W0 - S), (W - S) / np.linalg.norm(W - S)
    axis = np.cross(n0, n1)
    angle = math.atan2(np.linalg.norm(axis), float(n0 @ n1))
    R = pin.exp3(axis / np.linalg.norm(axis) * angle) if angle > 0 else np.eye(3)
    E = S + R @ (E0 - S)
    return geometry.swivel_point(tuple(S), tuple(E), tuple(W), a)[0]


@pytest.mark.parametrize("from_up_deg", [None, 5.0, 15.0])
def test_swivel_frame_spin_is_the_swivel_rate_of_a_carried_elbow(rng, from_up_deg):
    """geometry.swivel_frame_spin equals the central difference of the swivel of an elbow
    carried with the shoulder-wrist axis by the smallest rotation (no turn about n), also
    with the axis 5-15 deg from straight up, where the swivel coordinate spins fast."""
    a = (0.0, 0.0, -1.0)
    S = np.array([0.1, -0.2, 0.3])
    h = 1e-6
    for _ in range(20):
        if from_up_deg is None:
            d0 = rng.normal(size=3) * 0.4
        else:
            az = rng.uniform(-math.pi, math.pi)
            el = math.radians(from_up_deg)
            d0 = 0.45 * np.array([math.sin(el) * math.cos(az), math.sin(el) * math.sin(az),
                                  math.cos(el)])
        W0 = S + d0
        E0 = S + rng.normal(size=3) * 0.3
        W_dot = rng.normal(size=3)
        spin = geometry.swivel_frame_spin(tuple(S), tuple(W0), tuple(W_dot), a)

        fd = geometry.wrap(_carried(S, E0, W0, W_dot, h, a)
                           - _carried(S, E0, W0, W_dot, -h, a)) / (2 * h)
        assert spin == pytest.approx(fd, rel=1e-5, abs=1e-6)


def test_swivel_frame_spin_is_zero_without_wrist_motion_or_with_the_wrist_on_the_shoulder():
    a = (0.0, 0.0, -1.0)
    S = (0.0, 0.0, 0.0)
    assert geometry.swivel_frame_spin(S, (0.2, 0.1, -0.3), (0.0, 0.0, 0.0), a) == 0.0
    assert geometry.swivel_frame_spin(S, S, (1.0, 0.0, 0.0), a) == 0.0
    # moving the wrist along the axis turns nothing
    assert geometry.swivel_frame_spin(S, (0.2, 0.1, -0.3), (0.2, 0.1, -0.3), a) == \
        pytest.approx(0.0, abs=1e-12)
