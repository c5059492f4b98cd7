"""The shared argparse types (fpr_control.common.cli_types): each refuses a bad value with the reason, in one line."""
import argparse
import os

import pytest

from fpr_control.common import cli_types


@pytest.mark.parametrize("kind, text, words", [
    (cli_types.positive_float, "inf", "finite"), (cli_types.positive_float, "nan", "finite"),
    (cli_types.positive_float, "-1", "> 0"), (cli_types.positive_float, "0", "> 0"),
    (cli_types.positive_float, "ten", "not a number"),
    (cli_types.duration_s, "1e15", "longest run"), (cli_types.duration_s, "-inf", "finite"),
    (cli_types.seed, "-1", "[0, 4294967295]"), (cli_types.seed, str(2**32), "[0, 4294967295]"),
    (cli_types.seed, "1.5", "not an integer"), (cli_types.non_negative_int, "-3", ">= 0"),
])
def test_bad_numbers_are_refused(kind, text, words):
    with pytest.raises(argparse.ArgumentTypeError, match=words.replace("[", r"\[").replace("+", r"\+")):
        kind(text)


def test_good_numbers_pass():
    assert cli_types.positive_float("2.5") == 2.5 and cli_types.duration_s("600") == 600.0
    assert cli_types.seed("0") == 0 and cli_types.seed(str(2**32 - 1)) == 2**32 - 1


def test_an_output_folder_is_created_or_refused(tmp_path):
    assert cli_types.writable_folder(str(tmp_path / "a" / "b")).is_dir()
    blocker = tmp_path / "file"
    blocker.write_text("")
    with pytest.raises(argparse.ArgumentTypeError, match="cannot write to"):
        cli_types.writable_folder(str(blocker / "sub"))
    with pytest.raises(argparse.ArgumentTypeError, match="is a folder"):
        cli_types.writable_file(str(tmp_path))
    if os.geteuid() != 0:  # root writes anywhere
        locked = tmp_path / "locked"
        locked.mkdir(mode=0o500)
        with pytest.raises(argparse.ArgumentTypeError, match="cannot write to"):
            cli_types.writable_folder(str(locked))


def test_an_input_file_must_exist(tmp_path):
    with pytest.raises(argparse.ArgumentTypeError, match="no such file"):
        cli_types.existing_file(str(tmp_path / "missing.yaml"))
    with pytest.raises(argparse.ArgumentTypeError, match="no such file"):
        cli_types.existing_file(str(tmp_path))


def test_a_new_folder_must_not_exist_and_is_not_made(tmp_path):
    assert cli_types.new_folder(str(tmp_path / "bag" / "run1")) == tmp_path / "bag" / "run1"
    assert not (tmp_path / "bag").exists()
    with pytest.raises(argparse.ArgumentTypeError, match="exists already"):
        cli_types.new_folder(str(tmp_path))
    blocker = tmp_path / "file"
    blocker.write_text("")
    with pytest.raises(argparse.ArgumentTypeError, match="cannot write to"):
        cli_types.new_folder(str(blocker / "bag"))
