"""Numeric options out of their range are refused by the parser, naming the option and the
range (exit 2), before any work: `--views -1` used to end in numpy's "negative dimensions
are not allowed", `--views 0` in a long run that measured nothing, `eva head move nan 0` in
a servo error."""

import pytest

from app.cli import main

REFUSED = [
    (["objects", "train", "meshes", "--views", "-1"], "--views", "-1 is not from 1 to 1000"),
    (["eval", "objects", "--views", "0"], "--views", "0 is not from 1 to 1000"),
    (["eval", "objects", "--workers", "0"], "--workers", "0 is not from 1 to 64"),
    (["eval", "objects", "--seeds", "two"], "--seeds", "'two' is not a whole number"),
    (["eval", "faces", "--dataset", "d", "--seeds", "0"], "--seeds", "0 is not from 1 to 100"),
    (["eval", "speech", "--threshold", "7"], "--threshold", "7 is not a number from 0 to 1"),
    (["eval", "speech", "--threshold", "nan"], "--threshold", "nan is not a number from 0"),
    (["head", "move", "nan", "0"], "pan", "nan is not a number from -180 to 180"),
    (["head", "move", "0", "inf"], "tilt", "inf is not a number from -180 to 180"),
]


@pytest.mark.parametrize(("argv", "option", "why"), REFUSED)
def test_an_option_out_of_range_is_refused_naming_it(argv, option, why, capsys, tmp_path):
    data = argv[0] != "head"  # head move takes no data directory
    with pytest.raises(SystemExit) as ended:
        main([*argv, "--data-dir", str(tmp_path)] if data else argv)
    assert ended.value.code == 2
    err = capsys.readouterr().err
    assert f"argument {option}" in err and why in err, err
    assert "Traceback" not in err
    if data:
        assert not any(tmp_path.iterdir())  # nothing was started


def test_the_edges_of_a_range_are_accepted():
    from app.cli_args import decimal, whole

    assert whole(1, 1000)("1") == 1 and whole(1, 1000)("1000") == 1000
    assert decimal(0, 1)("0") == 0.0 and decimal(0, 1)("1") == 1.0
