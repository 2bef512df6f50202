"""Every script: a bad option, option value or output path is exit 2 with one line on stderr."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest
from _scripts import load_script

from exo_ctrl import cli
from exo_ctrl.exceptions import ExoCtrlError

ROOT = Path(__file__).resolve().parent.parent
SCRIPTS = ("bench", "evaluate_reference", "evaluate_swivel", "make_urdf",
           "show_feasible_swivel", "show_pose", "simulate_control", "validate_ik")


def _script(name: str):
    return load_script(name, f"cli_{name}")


@pytest.fixture(scope="module")
def paths(tmp_path_factory):
    """A folder, a regular file, and a path below that file (which cannot be created)."""
    d = tmp_path_factory.mktemp("cli")
    f = d / "a_file.txt"
    f.write_text("x")
    return {"dir": str(d), "file": str(f), "under_file": str(f / "out.json")}


# (script, argv) pairs that must fail before any work; {dir}, {file}, {under_file} filled in.
BAD = [
    ("bench", ["--only", "bogus"]), ("bench", ["--seed", "-1"]), ("bench", ["--seed", "abc"]),
    ("bench", ["--json", "{dir}"]), ("bench", ["--json", "{under_file}"]),
    ("evaluate_reference", ["--n", "0"]), ("evaluate_reference", ["--grid", "2"]),
    ("evaluate_reference", ["--seed", "1.5"]), ("evaluate_reference", ["--json", "{dir}"]),
    ("evaluate_reference", ["--plots", "{file}"]),
    ("evaluate_swivel", ["--participant", "ADL001", "--trials", "abc"]),
    ("evaluate_swivel", ["--participant", "ADL001", "--trials", "0"]),
    ("evaluate_swivel", ["--participant", "ADL001", "--tasks", "XYZ"]),
    ("evaluate_swivel", ["--participant", "ADL001", "--max-gap-frames", "-1"]),
    ("evaluate_swivel", ["--participant", "ADL001", "--exclude-extended-deg", "nan"]),
    ("evaluate_swivel", ["--participant", "ADL001", "--json", "{dir}"]),
    ("evaluate_swivel", ["--participant", "ADL001", "--save-params", "{dir}"]),
    ("evaluate_swivel", ["--participant", "ADL001", "--plots", "{file}"]),
    ("evaluate_swivel", ["--participant", "ADL001", "--calibrate-on-trials", "-3"]),
    ("make_urdf", ["--out-dir", "{file}"]),
    ("show_feasible_swivel", ["--samples", "1"]), ("show_feasible_swivel", ["--seed", "-1"]),
    ("show_feasible_swivel", ["--q", "0", "0", "0", "nan", "0", "0", "0"]),
    ("show_feasible_swivel", ["--json", "{dir}"]), ("show_feasible_swivel", ["--plots", "{file}"]),
    ("show_pose", ["--q", "0", "0", "0", "60", "0", "0", "0", "--html", "{dir}"]),
    ("show_pose", ["--q", "0", "0", "0", "60", "0", "0", "0", "--png", "{under_file}"]),
    ("show_pose", ["--q", "0", "0", "0", "60", "0", "0", "0", "--json", "{dir}"]),
    ("show_pose", ["--q", "0", "0", "0", "60", "0", "0", "0", "--width", "0"]),
    ("show_pose", ["--q", "0", "0", "0", "60", "0", "0", "0", "--fps", "-1"]),
    ("show_pose", ["--q", "0", "0", "0", "60", "0", "0", "0", "--upper-arm-m", "0"]),
    ("show_pose", ["--target", "0.3", "-0.2", "-0.15", "--swivel-deg", "inf"]),
    ("show_pose", ["--target", "0.3", "-0.2", "-0.15"]),
    ("show_pose", ["--target", "5", "5", "5", "--swivel-deg", "0", "--html", "{dir}/x.html"]),
    ("simulate_control", ["--seed", "-7"]), ("simulate_control", ["--configs", "0"]),
    ("simulate_control", ["--duration-s", "0"]), ("simulate_control", ["--duration-s", "inf"]),
    ("simulate_control", ["--faults-per-kind", "x"]), ("simulate_control", ["--json", "{dir}"]),
    ("simulate_control", ["--plots", "{file}"]),
    ("validate_ik", ["--samples", "0"]), ("validate_ik", ["--samples", "abc"]),
    ("validate_ik", ["--seed", "-1"]), ("validate_ik", ["--down", "0", "0", "nan"]),
    ("validate_ik", ["--json", "{dir}"]), ("validate_ik", ["--plots", "{under_file}"]),
    ("validate_ik", ["--no-such-option"]),
    ("validate_ik", ["--samples", "5", "--urdf", "{file}", "--no-progress"]),
]


@pytest.mark.parametrize(("script", "argv"), BAD, ids=[f"{s}:{' '.join(a)}" for s, a in BAD])
def test_bad_option_or_output_path_exits_2_with_one_line(script, argv, paths, capsys):
    """Every bad option value, unknown option, unwritable output or project error: exit 2, one
    ``error:`` line on stderr, no traceback."""
    mod = _script(script)
    filled = [a.format(**paths) for a in argv]
    assert mod.main(filled) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: "), err


def test_option_types_check_ranges():
    """cli.integer and cli.real accept in-range values and refuse the rest with the range."""
    parse_int = cli.integer(0, 10)
    assert parse_int("7") == 7
    for bad in ("-1", "11", "1.5", "abc", ""):
        with pytest.raises(argparse.ArgumentTypeError, match=r"\[0, 10\]"):
            parse_int(bad)
    parse_real = cli.real(0.0, 1.0, above=True)
    assert parse_real("0.5") == 0.5
    for bad in ("0", "1.5", "nan", "inf", "x"):
        with pytest.raises(argparse.ArgumentTypeError, match=r"\(0, 1\]"):
            parse_real(bad)


def test_run_cli_turns_os_errors_into_exit_2(capsys):
    """An output that fails while being written (here a folder opened as a file) is exit 2."""

    def body(_argv):
        open(ROOT, "w")  # noqa: SIM115 - the failure is the point

    assert cli.run_cli(body, []) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: cannot access") and err.count("\n") == 1


def test_run_cli_passes_statuses_and_project_errors(capsys):
    """main's own status passes through; ExoCtrlError and SystemExit('msg') become 2."""
    assert cli.run_cli(lambda _a: 0, []) == 0
    assert cli.run_cli(lambda _a: 1, []) == 1

    def fail(_a):
        raise ExoCtrlError("bad thing")

    assert cli.run_cli(fail, []) == 2

    def need(_a):
        raise SystemExit("--plots needs matplotlib")

    assert cli.run_cli(need, []) == 2
    assert capsys.readouterr().err.splitlines() == ["error: bad thing",
                                                    "error: --plots needs matplotlib"]
