"""sim / compare / sweep / freqresp: bad input exits 2 naming the option, before anything runs."""

import pytest

import hil.study
from hil.cli import main


@pytest.fixture
def no_run(monkeypatch):
    def boom(*a, **k):
        raise AssertionError("a simulation ran despite bad input")

    monkeypatch.setattr(hil.study, "simulate", boom)
    monkeypatch.setattr(hil.study, "drr_sweep", boom)


@pytest.mark.parametrize("argv, option", [
    (["sim", "--controller", "pid"], "--controller"),
    (["sim", "no-such-scenario"], "--scenario"),
    (["sim", "--scenario", "no-such-scenario"], "--scenario"),
    (["sim", "--duration", "-5"], "--duration"),
    (["sim", "--duration", "0"], "--duration"),
    (["sim", "--eta", "0"], "--eta"),
    (["sim", "--r-adv", "-1"], "--r-adv"),
    (["sim", "--seed", "-1"], "--seed"),
    (["sim", "--set", "sea.bogus=1"], "--set"),
    (["sim", "--plot", "out.jpg"], "--plot"),
    (["sweep", "--gains", "10,0,50"], "--gains"),
    (["sweep", "--gains", "10,-25"], "--gains"),
    (["sweep", "--gains", "ten"], "--gains"),
    (["sweep", "--seeds", "0"], "--seeds"),
    (["sweep", "--duration", "-1"], "--duration"),
    (["compare", "no-such-scenario"], "--scenario"),
    (["freqresp", "--gains", "0"], "--gains"),
    (["freqresp", "--r-adv-list", "10,-1"], "--r-adv-list"),
    (["freqresp", "--seeds", "0"], "--seeds"),
    (["compare", "--controllers", "lqr,pid"], "--controllers"),
])
def test_bad_input_exit_2(argv, option, capsys, no_run):
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    assert option in capsys.readouterr().err
