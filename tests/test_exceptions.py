"""The exception hierarchy: one base class, data carried as attributes, readable messages."""

from __future__ import annotations

import inspect

import pytest

import exo_ctrl
from exo_ctrl import exceptions


def test_every_exception_is_an_exo_ctrl_error():
    """Every exception class of the package subclasses ExoCtrlError (in exo_ctrl.exceptions)."""
    classes = [c for _, c in inspect.getmembers(exceptions, inspect.isclass)
               if issubclass(c, BaseException) and c.__module__ == exceptions.__name__]
    assert len(classes) >= 15
    for cls in classes:
        assert issubclass(cls, exo_ctrl.ExoCtrlError), cls
        assert getattr(exo_ctrl.exceptions, cls.__name__) is cls
        if cls.__name__ in exo_ctrl.__all__:  # the common ones are also at the top level
            assert getattr(exo_ctrl, cls.__name__) is cls


def test_builtin_bases_let_callers_catch_generically():
    """InvalidInputError is a ValueError and the name lookups are KeyErrors."""
    assert issubclass(exo_ctrl.InvalidInputError, ValueError)
    assert issubclass(exo_ctrl.exceptions.FrameNotFound, KeyError)
    with pytest.raises(KeyError):
        exo_ctrl.load_arm().frame_id("nose")


def test_messages_carry_the_data():
    """Messages say what was wrong and what would be right."""
    err = exo_ctrl.UnreachableError(0.7, (0.02, 0.58))
    assert "0.7" in str(err) and "0.58" in str(err) and err.reach == (0.02, 0.58)
    err = exo_ctrl.exceptions.JointLimitError("elbow_flexion", 3.0, 0.0, 2.6)
    assert "elbow_flexion" in str(err) and "2.6" in str(err)
    err = exo_ctrl.exceptions.FrameNotFound("nose", ["hand", "wrist_center"])
    assert str(err) == "frame 'nose' not found; available: hand, wrist_center"
    err = exo_ctrl.NoFeasibleSolution({"shoulder- elbow+ wrist+": [("j4", 3.0, 0.0, 2.6, 0.4)]})
    assert "j4 by 0.4" in str(err)
    err = exo_ctrl.exceptions.MarkerMissing(["RLEP"], file="x.csv", available=["RSHO1"])
    assert "RLEP" in str(err) and "x.csv" in str(err) and "RSHO1" in str(err)


def test_run_cli_turns_project_errors_into_exit_2(capsys):
    """run_cli passes a script's status through and maps an ExoCtrlError to 2 with its message."""
    from exo_ctrl.cli import run_cli

    assert run_cli(lambda argv: 0, []) == 0

    def failing(argv):
        raise exo_ctrl.UnreachableError(0.9, (0.02, 0.58))

    assert run_cli(failing, []) == 2
    assert capsys.readouterr().err.startswith("error: wrist centre at 0.9 m")
    with pytest.raises(ZeroDivisionError):  # other errors are bugs: not hidden
        run_cli(lambda argv: 1 // 0, [])
