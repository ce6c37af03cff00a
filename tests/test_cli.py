"""The CLI skeleton: discovery, conventions, exit codes."""

import subprocess
import sys

import pytest

from hil.cli import main


def test_help_lists_subcommands(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--help"])
    assert exc.value.code == 0
    assert "validate" in capsys.readouterr().out


def test_no_command_is_usage_error():
    with pytest.raises(SystemExit) as exc:
        main([])
    assert exc.value.code == 2


def test_validate_unknown_group_exit_2(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["validate", "--only", "no-such-group"])
    assert exc.value.code == 2
    assert "--only" in capsys.readouterr().err


def test_console_script_installed():
    out = subprocess.run([sys.executable, "-m", "hil.cli", "--help"], capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0 and "phoenix-hil" in out.stdout


def test_module_entry_maps_usage_error_to_exit_2():
    """``python -m hil.cli`` must behave as the installed ``phoenix-hil`` on usage errors."""
    out = subprocess.run([sys.executable, "-m", "hil.cli", "sim", "--duration", "-1"],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 2, out.stderr
    assert "--duration" in out.stderr
