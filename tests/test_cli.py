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


@pytest.mark.parametrize("factory, text, value", [
    ("positive_float", "2.5", 2.5), ("nonneg_int", "0", 0), ("positive_int", "3", 3)])
def test_option_types_accept(factory, text, value):
    import hil.cli

    assert getattr(hil.cli, factory)("--x")(text) == value


@pytest.mark.parametrize("factory, text, why", [
    ("positive_float", "0", "must be > 0"), ("positive_float", "inf", "must be > 0"),
    ("positive_float", "nan", "must be > 0"), ("positive_float", "x", "must be a number"),
    ("nonneg_int", "-1", "must be >= 0"), ("nonneg_int", "1.5", "must be an integer"),
    ("positive_int", "0", "must be >= 1"), ("nonneg_float", "-0.5", "must be >= 0"),
    ("nonneg_float", "nan", "must be >= 0")])
def test_option_types_reject_naming_the_option(factory, text, why):
    import argparse

    import hil.cli

    with pytest.raises(argparse.ArgumentTypeError, match=f"--x {why}"):
        getattr(hil.cli, factory)("--x")(text)


def test_positive_float_list_names_the_option():
    from hil.cli import UsageError, positive_float_list

    assert positive_float_list("10,25.5", "--gains") == [10.0, 25.5]
    for bad in ("10,0", "10,ten", "", "10,,20"):
        with pytest.raises(UsageError, match="--gains"):
            positive_float_list(bad, "--gains")


@pytest.mark.parametrize("argv, option", [
    (["bus", "demo", "--ticks", "0"], "--ticks"),
    (["bus", "demo", "--spin-us", "-5"], "--spin-us"),
    (["bus", "dump", "--count", "-1"], "--count"),
])
def test_bus_numeric_options_refused_naming_the_option(argv, option, capsys):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    assert option in capsys.readouterr().err
