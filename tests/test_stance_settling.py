"""scripts/stance_settling.py: the held stance's power by second, as docs/model.md quotes it."""

import importlib.util
import pathlib

import pytest

SCRIPT = pathlib.Path(__file__).resolve().parents[1] / "scripts" / "stance_settling.py"


def _script():
    spec = importlib.util.spec_from_file_location("stance_settling", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_table_has_a_column_a_second_and_the_bench_reading(capsys):
    pytest.importorskip("mujoco")
    assert _script().main(["--hold", "2", "--modes", "cLS", "cHS"]) == 0
    rows = {tuple(c.strip() for c in line.split("|")[1:3]): [c.strip() for c in line.split("|")[3:-1]]
            for line in capsys.readouterr().out.splitlines()[2:]}
    in_place = rows[("InPlaceHop-v0", "cHS")]
    assert len(in_place) == 2 + 3 and all(float(c) == float(c) for c in in_place)  # two seconds, three more
    assert float(in_place[0]) == pytest.approx(float(in_place[-1]))  # the first second is the 1 s hold's reading
    assert rows[("BoomHop-v0", "cLS")][0] == "no stance"  # cLS lands on the obstacle: no stance after the hops


def test_a_hold_under_a_second_is_one_clear_error(capsys):
    with pytest.raises(SystemExit) as exit_:
        _script().main(["--hold", "0.5"])
    assert exit_.value.code == 2
    assert "--hold 0.5 is invalid; valid: a finite time >= 1 s" in capsys.readouterr().err
