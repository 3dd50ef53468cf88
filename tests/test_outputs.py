"""Output paths: a command that cannot write where it is told says so before any work,
naming the path, and leaves no empty folder behind when it fails (dwenv.outputs)."""

from __future__ import annotations

import os

import pytest

from dwenv import cli
from dwenv.cli import main
from dwenv.outputs import prepare_output, remove_created


def test_prepare_output_makes_the_folders_and_says_which(tmp_path):
    target = tmp_path / "a" / "b" / "c"
    created = prepare_output(target)
    assert target.is_dir()
    assert created == [tmp_path / "a", tmp_path / "a" / "b", target]
    assert list(target.iterdir()) == []  # the probe file is gone
    assert prepare_output(target) == []  # all there now
    (tmp_path / "a" / "b" / "keep.txt").write_text("x")
    remove_created(created)  # c is empty and goes; b holds a file, so b and a stay
    assert not target.exists() and (tmp_path / "a" / "b").is_dir()
    # a file output makes only its folder
    created = prepare_output(tmp_path / "d" / "episode.npz", file=True)
    assert created == [tmp_path / "d"] and not (tmp_path / "d" / "episode.npz").exists()


def test_prepare_output_names_what_it_cannot_write(tmp_path):
    blocker = tmp_path / "file.txt"
    blocker.write_text("x")
    with pytest.raises(ValueError, match=r"out = '.*file\.txt': '.*file\.txt' is a file, "
                                         r"not a folder"):
        prepare_output(blocker)
    with pytest.raises(ValueError, match=r"cannot write there \(Not a directory\)"):
        prepare_output(blocker / "sub" / "deeper")
    with pytest.raises(ValueError, match=r"is a folder; give a file name"):
        prepare_output(tmp_path, file=True)
    if os.path.isdir("/proc/self"):  # a kernel folder nobody can make anything in
        with pytest.raises(ValueError, match=r"out = '/proc/dwenv_x': cannot write there"):
            prepare_output("/proc/dwenv_x")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file.txt"]  # nothing left


def test_a_bad_out_stops_the_command_before_its_episode(tmp_path, capsys):
    blocker = tmp_path / "file.txt"
    blocker.write_text("x")
    assert main(["record", "--policy", "orca", "--out", str(blocker / "ep.npz")]) == 2
    captured = capsys.readouterr()
    assert "dwenv record: error: out = " in captured.err
    assert "is a file, not a folder" in captured.err and "Traceback" not in captured.err
    assert "episode:" not in captured.out  # nothing was flown
    assert main(["fig4", "--out", str(blocker / "sub")]) == 2
    assert "cannot write there (Not a directory)" in capsys.readouterr().err


def test_a_failed_command_leaves_no_empty_output_folder(tmp_path, capsys):
    out = tmp_path / "new" / "run"
    assert main(["eval", "--policy", "orca", "--episodes", "0", "--out", str(out)]) == 2
    assert "episodes = 0" in capsys.readouterr().err
    assert not (tmp_path / "new").exists()


def test_an_os_error_names_its_file(tmp_path, capsys, monkeypatch):
    def fails(args):
        raise PermissionError(13, "Permission denied", str(tmp_path / "table1.json"))

    monkeypatch.setattr(cli, "cmd_fig4", fails)
    assert main(["fig4", "--out", str(tmp_path / "f")]) == 1
    err = capsys.readouterr().err
    assert err.strip() == f"dwenv fig4: error: {tmp_path / 'table1.json'}: Permission denied"
    assert not (tmp_path / "f").exists()  # made for the run, empty, taken back


@pytest.mark.parametrize("flag", ["--seed", "--heldout-seed"])
def test_negative_seeds_are_refused_by_name(flag, capsys):
    argv = (["tune-shape", "--policy", "orca", "--shape", "cylinder", flag, "-1"]
            if flag == "--heldout-seed" else ["eval", "--policy", "orca", flag, "-1"])
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert exc.value.code == 2
    assert f"argument {flag}: '-1': must be an integer >= 0" in capsys.readouterr().err


def test_a_training_run_that_fails_before_writing_leaves_no_folder(tmp_path, monkeypatch):
    pytest.importorskip("stable_baselines3")
    import dwenv.training as training

    def broken(*args, **kwargs):
        raise RuntimeError("the env could not be built")

    monkeypatch.setattr(training, "DownwashVecEnv", broken)  # fails after --out is made
    out = tmp_path / "runs" / "x"
    with pytest.raises(RuntimeError, match="could not be built"):
        training.main(["--out", str(out), "--total-steps", "64"])
    assert not (tmp_path / "runs").exists()
