"""``bundleimpact study`` takes ``--debug`` like every other subcommand, before or after its name.

The README ("Command line"): errors are one line, ``--debug`` shows the traceback, and an internal error
(exit 2) asks for a report with ``--debug``.
"""

from __future__ import annotations

import pytest

pytest.importorskip("zarr", reason="study stores need the 'study' extra (zarr)")

from bundleimpact.cli import main  # noqa: E402
from bundleimpact.studies import run as study_run  # noqa: E402

MISSING = "bundleimpact: error: study file 'nope' does not exist; shipped studies: "


@pytest.mark.parametrize("argv", [["study", "--debug", "nope"], ["study", "nope", "--debug"],
                                  ["--debug", "study", "nope"]])
def test_debug_shows_the_traceback_then_the_line(capsys, argv):
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert err.startswith("Traceback (most recent call last):"), err
    assert err.splitlines()[-1].startswith(MISSING), err


def test_without_debug_one_line(capsys):
    assert main(["study", "nope"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(MISSING), err


@pytest.mark.parametrize("debug", [False, True])
def test_an_internal_error_is_one_line_asking_for_a_report(capsys, monkeypatch, tmp_path, debug):
    def broken(*args, **kwargs):  # noqa: ANN002, ANN003, ANN202
        raise RuntimeError("boom")

    monkeypatch.setattr(study_run, "run_study", broken)
    argv = ["study", "solo12_drop", "--store", str(tmp_path / "s.zarr"), "--scheduler", "serial"]
    assert main([*argv, "--debug"] if debug else argv) == 2
    err = capsys.readouterr().err
    line = ("bundleimpact: error: internal error (RuntimeError: boom); please report it with the output of the "
            "same command run with --debug\n")
    assert err.endswith(line), err
    assert ("Traceback (most recent call last):" in err) == debug and (err == line) != debug, err
