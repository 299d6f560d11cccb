"""``thermokit keys`` and ``thermokit central`` on the command line."""

from __future__ import annotations

import pytest
from typer.testing import CliRunner

pytest.importorskip("zmq")

from thermokit import InvalidInputError
from thermokit.cli import app
from thermokit.transport import load_allow_list

runner = CliRunner(env={"COLUMNS": "200"})


def test_keys_new_and_allow(tmp_path):
    result = runner.invoke(
        app, ["keys", "new", "node-7", "--out", str(tmp_path / "k"), "--allow",
              str(tmp_path / "allow")],
    )  # fmt: skip
    assert result.exit_code == 0, result.output
    assert (tmp_path / "k" / "node-7.key_secret").exists()
    assert list(load_allow_list(tmp_path / "allow").values()) == ["node-7"]
    again = runner.invoke(app, ["keys", "new", "node-7", "--out", str(tmp_path / "k")])
    assert again.exit_code != 0 and "--overwrite" in str(again.exception)


def test_central_help_and_export_errors(tmp_path):
    result = runner.invoke(app, ["central", "--help"])
    assert result.exit_code == 0
    assert all(c in result.output for c in ("serve", "export", "loadtest", "add-operator"))
    result = runner.invoke(
        app, ["central", "export", "--db", f"sqlite:///{tmp_path / 'c.sqlite'}", "--out",
              str(tmp_path / "o"), "--format", "xlsx"],
    )  # fmt: skip
    assert isinstance(result.exception, InvalidInputError)


def test_add_operator(tmp_path):
    users = tmp_path / "operators"
    ok = runner.invoke(app, ["central", "add-operator", "eve", "--users", str(users),
                             "--password", "long enough"])  # fmt: skip
    assert ok.exit_code == 0 and users.read_text().startswith("eve:pbkdf2_sha256$")
    bad = runner.invoke(app, ["central", "add-operator", "eve", "--users", str(users),
                              "--password", "short"])  # fmt: skip
    assert isinstance(bad.exception, InvalidInputError)
