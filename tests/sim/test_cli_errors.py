"""The command line turns any PointcogError a command lets through into one line and exit 2; --debug shows it."""

from __future__ import annotations

import pytest

from pointcog.models import ModelError
from sim import cli


def _raise(exc: Exception):
    def command(args) -> int:
        raise exc

    return command


def test_an_uncaught_pointcog_error_is_one_line_and_exit_2(monkeypatch, capsys, tmp_path) -> None:
    monkeypatch.setattr(cli, "_cmd_render", _raise(ModelError(tmp_path / "hand.onnx", "sha256 does not match")))
    assert cli.main(["render", "scene.yaml", "--out", "o"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("pointcog render: ") and "hand.onnx: sha256 does not match" in err
    assert "Traceback" not in err


def test_debug_shows_the_error_itself(monkeypatch, tmp_path) -> None:
    monkeypatch.setattr(cli, "_cmd_render", _raise(ModelError(tmp_path / "hand.onnx", "sha256 does not match")))
    with pytest.raises(ModelError, match="sha256 does not match"):
        cli.main(["--debug", "render", "scene.yaml", "--out", "o"])


def test_other_exceptions_are_not_swallowed(monkeypatch) -> None:
    monkeypatch.setattr(cli, "_cmd_render", _raise(ZeroDivisionError("a bug, not bad input")))
    with pytest.raises(ZeroDivisionError):
        cli.main(["render", "scene.yaml", "--out", "o"])
