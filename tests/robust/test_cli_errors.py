"""No traceback reaches a user: every command with a bad argument of each kind, internal errors, signals.

Bad input: exit 2 and one line.  Ctrl-C or SIGTERM: exit 130.  A failing
machine (an OSError such as ENOSPC): exit 1 and one line naming the path.
An unexpected internal error: exit 1, one line saying what failed and where
the full traceback was written.
"""

from __future__ import annotations

import argparse
import errno
import os
import signal
import time
from pathlib import Path

import pytest

from runner.cli import run as cli_run
from runner.cli.main import ERROR_LOG, EXIT_BAD_INPUT, EXIT_FAILED, EXIT_INTERRUPTED, build_parser, main
from sumo_net import arguments

#: The project's option types and a value of each kind each must refuse.
BAD_NUMBERS = {arguments.positive_int: ["0", "-1", "abc", "1.5", ""],
               arguments.seed: ["-1", str(arguments.MAX_SEED + 1), "x"],
               arguments.positive_float: ["0", "-1", "nan", "inf", "-inf", "1e999", "x"],
               arguments.non_negative_float: ["-1", "nan", "inf", "x"]}


def commands() -> dict[str, argparse.ArgumentParser]:
    """Every (sub)command of ``massgrade``, by its words, e.g. ``"net build"``."""
    found: dict[str, argparse.ArgumentParser] = {}

    def walk(parser, words):
        subparsers = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
        if not subparsers:
            found[" ".join(words)] = parser
        for action in subparsers:
            for name, child in action.choices.items():
                walk(child, [*words, name])

    walk(build_parser(), [])
    return found


COMMANDS = commands()


def _required_args(parser: argparse.ArgumentParser, tmp_path: Path) -> list[str]:
    """Arguments that satisfy the parser's required positionals and options (paths that do not exist)."""
    argv = []
    for action in parser._actions:
        if action.option_strings and action.required:
            argv += [action.option_strings[0], str(tmp_path / f"missing_{action.dest}")]
        elif not action.option_strings and action.nargs in (None, "+", "*") and action.dest != "help":
            argv.append(str(tmp_path / f"missing_{action.dest}"))
    return argv


def _one_line_error(capsys, code: int, expected: int = EXIT_BAD_INPUT) -> str:
    err = capsys.readouterr().err
    assert code == expected, err
    assert err.count("\n") == 1 and "error" in err and "Traceback" not in err, err
    return err


def test_every_command_is_found():
    assert {"run", "batch", "estimate", "net build", "report", "paper", "init"} <= set(COMMANDS)
    assert len(COMMANDS) >= 15


@pytest.mark.parametrize("words", sorted(COMMANDS))
def test_an_unknown_option_and_a_missing_argument(words, capsys, tmp_path):
    with pytest.raises(SystemExit) as exit_info:
        main([*words.split(), *_required_args(COMMANDS[words], tmp_path), "--no-such-option"])
    assert "unrecognized arguments: --no-such-option" in _one_line_error(capsys, exit_info.value.code)
    required = [a for a in COMMANDS[words]._actions if a.required]
    if required:
        with pytest.raises(SystemExit) as exit_info:
            main(words.split())
        assert "required" in _one_line_error(capsys, exit_info.value.code)


def _typed_options() -> list[tuple[str, str, str]]:
    cases = [(words, action.option_strings[0], bad) for words, parser in COMMANDS.items()
             for action in parser._actions if action.type in BAD_NUMBERS for bad in BAD_NUMBERS[action.type]]
    assert len({(w, o) for w, o, _ in cases}) >= 12  # every number option of every command
    return cases


@pytest.mark.parametrize(("words", "option", "value"), _typed_options())
def test_a_bad_number_for_every_number_option(words, option, value, capsys, tmp_path):
    argv = [*words.split(), *_required_args(COMMANDS[words], tmp_path), f"{option}={value}"]
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert f"argument {option}" in _one_line_error(capsys, exit_info.value.code)


@pytest.mark.parametrize("words", sorted(set(COMMANDS) - {"paper"}))  # paper reads no file
def test_paths_that_do_not_exist_are_bad_input(words, capsys, tmp_path):
    """Every input path pointing nowhere (``init``, which takes only an output folder: a file instead)."""
    (tmp_path / "a_file").write_text("x")
    missing = str(tmp_path / "missing.toml")
    argv = {"init": [str(tmp_path / "a_file")], "run": [missing], "estimators": [missing],
            "net build": ["--spec", missing, "--out", str(tmp_path / "n")]}.get(words)
    argv = _required_args(COMMANDS[words], tmp_path) if argv is None else argv
    assert main([*words.split(), *argv]) == EXIT_BAD_INPUT
    assert str(tmp_path) in _one_line_error(capsys, EXIT_BAD_INPUT)


@pytest.mark.parametrize("argv", [
    ["run", "{binary}"], ["estimators", "{binary}"], ["net", "build", "--spec", "{binary}", "--out", "{tmp}/n"],
    ["estimate", "{binary}", "--vehicle", "{empty}", "--out", "{tmp}/e"],
    ["estimate", "{empty_csv}", "--vehicle", "{empty}", "--out", "{tmp}/e"],
    ["estimate", "{empty_csv}", "--vehicle", "{binary}", "--out", "{tmp}/e"],
    ["replay", "{tmp}", "--estimators", "{binary}"], ["run", "--out", "{binary}"],
    ["summary", "{binary}"], ["report", "{tmp}"], ["map", "{tmp}"], ["conditions", "{tmp}"], ["scores", "{tmp}"],
    ["compare", "{tmp}", "{tmp}"], ["net", "show", "{tmp}"], ["batch", "--out", "{tmp}/b", "{binary}"],
    ["batch", "--out", "{tmp}/b", "--scheduler", "bogus://nowhere:1"], ["paper", "--cases", "none", "--out", "{tmp}/p"],
], ids=lambda argv: "-".join(a for a in argv if "{" not in a))
def test_files_of_the_wrong_kind_are_bad_input(argv, capsys, tmp_path):
    """A binary file where a TOML or log belongs, an empty log or vehicle file, a folder that is no run."""
    (tmp_path / "binary.csv").write_bytes(bytes(range(256)))
    (tmp_path / "empty.csv").write_bytes(b"")
    (tmp_path / "empty.toml").write_text("")
    names = {"binary": tmp_path / "binary.csv", "empty": tmp_path / "empty.toml", "empty_csv": tmp_path / "empty.csv",
             "tmp": tmp_path}
    assert main([arg.format(**names) for arg in argv]) == EXIT_BAD_INPUT
    _one_line_error(capsys, EXIT_BAD_INPUT)


def _failing(monkeypatch, error: BaseException | None):
    """Make ``massgrade run`` fail with ``error`` (None: a real SIGTERM to this process) as it reads the experiment."""
    def fail(path):
        if error is None:
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(10)
        raise error

    monkeypatch.setattr(cli_run, "load_experiment", fail)


def test_an_internal_error_is_one_line_and_a_log_in_the_run_directory(monkeypatch, capsys, tmp_path):
    _failing(monkeypatch, RuntimeError("boom\nsecond line"))
    code = main(["run", "--out", str(tmp_path)])
    err = _one_line_error(capsys, code, EXIT_FAILED)
    log = tmp_path / ERROR_LOG
    assert "internal error in 'run': RuntimeError: boom (full traceback in " in err and str(log) in err
    text = log.read_text()
    assert "Traceback (most recent call last)" in text and "in fail" in text and "second line" in text


def test_an_internal_error_without_a_run_directory_logs_to_a_temporary_file(monkeypatch, capsys, tmp_path):
    _failing(monkeypatch, KeyError("k"))
    err = _one_line_error(capsys, main(["run", "--out", str(tmp_path / "not_yet")]), EXIT_FAILED)
    log = Path(err.rsplit("full traceback in ", 1)[1].rstrip(")\n"))
    try:
        assert log.parent != tmp_path and "KeyError" in log.read_text()
    finally:
        log.unlink()


def test_a_full_disk_names_the_path(monkeypatch, capsys, tmp_path):
    _failing(monkeypatch, OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(tmp_path / "steps" / "x.parquet")))
    err = _one_line_error(capsys, main(["run", "--out", str(tmp_path)]), EXIT_FAILED)
    assert f"{tmp_path}/steps/x.parquet: No space left on device" in err
    assert not (tmp_path / ERROR_LOG).exists()


@pytest.mark.parametrize("error", [KeyboardInterrupt(), None], ids=["ctrl-c", "SIGTERM"])
def test_ctrl_c_and_sigterm_exit_130(error, monkeypatch, capsys, tmp_path):
    _failing(monkeypatch, error)
    before = signal.getsignal(signal.SIGTERM)
    assert main(["run", "--out", str(tmp_path)]) == EXIT_INTERRUPTED
    assert capsys.readouterr().err == "massgrade: stopped by Ctrl-C or SIGTERM\n"
    assert signal.getsignal(signal.SIGTERM) == before  # main's handler is removed again
