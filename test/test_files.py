"""Reading user files: no hang on a FIFO, no endless read of a device, no alias bomb, no
recursion bomb, no unreadable huge number; every refusal names the file."""

import os
import shutil
import subprocess
import sys
import threading
from pathlib import Path

import pytest

from cable_gallop_ros import aero_file, config, files, model_file, parameters
from cable_gallop_ros.errors import UserError

LOADERS = {
    "cable": lambda p: config.load_cable(p),
    "aero": lambda p: aero_file.load_aero(p),
    "params": lambda p: parameters.load_parameters_file(p),
    "model": lambda p: model_file.load_model(p),
}


def _refused(loader, path, *words, seconds=5.0):
    """The loader refuses ``path`` with a user error naming it, within ``seconds``."""
    outcome = []

    def run():
        try:
            loader(path)
            outcome.append(None)
        except UserError as exc:
            outcome.append(str(exc))
        except BaseException as exc:  # noqa: BLE001 - any other escape fails the test
            outcome.append(exc)

    worker = threading.Thread(target=run, daemon=True)
    worker.start()
    worker.join(seconds)
    assert not worker.is_alive(), f"{path} hung the loader"
    (message,) = outcome
    assert isinstance(message, str), f"not a clean user error: {message!r}"
    assert str(path) in message
    for word in words:
        assert word in message, message


@pytest.mark.parametrize("kind", sorted(LOADERS))
def test_a_fifo_is_refused_at_once(tmp_path, kind):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    _refused(LOADERS[kind], fifo, "not a regular file")


@pytest.mark.parametrize("kind", sorted(LOADERS))
def test_a_device_is_refused_instead_of_read_forever(kind):
    _refused(LOADERS[kind], "/dev/zero", "not a regular file")


@pytest.mark.parametrize("kind", ["cable", "params"])
def test_a_folder_is_refused(tmp_path, kind):
    _refused(LOADERS[kind], tmp_path, "folder")


def test_a_yaml_alias_bomb_is_refused_quickly(tmp_path):
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x]"]
    for k in range(1, 9):
        refs = ", ".join([f"*a{k - 1}"] * 9)
        lines.append(f"a{k}: &a{k} [{refs}]")
    path = tmp_path / "bomb.yaml"
    path.write_text("schema: cable_gallop_ros/cable/1\ndescription: x\n" + "\n".join(lines))
    _refused(LOADERS["cable"], path, "aliases")


@pytest.mark.parametrize("kind", ["cable", "params"])
def test_deep_yaml_nesting_is_refused(tmp_path, kind):
    path = tmp_path / "deep.yaml"
    path.write_text("a: " + "[" * 5000 + "]" * 5000)
    _refused(LOADERS[kind], path, "nested")


def test_deep_json_nesting_is_refused_without_recursion_error(tmp_path):
    path = tmp_path / "deep.model.json"
    path.write_text("[" * 200_000)
    _refused(LOADERS["model"], path, "nested")


def test_an_integer_of_5000_digits_is_refused_naming_the_line(tmp_path):
    yaml_path = tmp_path / "huge.yaml"
    yaml_path.write_text("schema: cable_gallop_ros/cable/1\nname: x\nmass: " + "7" * 5000)
    _refused(LOADERS["cable"], yaml_path, "line 3", "integer too large")
    json_path = tmp_path / "huge.model.json"
    json_path.write_text('{"format": ' + "7" * 5000 + "}")
    _refused(LOADERS["model"], json_path, "digits")


def test_a_file_over_the_size_limit_is_refused_before_reading(tmp_path, monkeypatch):
    path = tmp_path / "big.yaml"
    path.write_text("a: 1\n" * 1000)
    monkeypatch.setattr(files, "MAX_CONFIG_BYTES", 100)
    with pytest.raises(files.FileInputError, match="too large"):
        files.read_text(path, "cable description", files.MAX_CONFIG_BYTES)


# ---------------------------------------------------------------------------
# outputs never overwrite inputs


def test_an_output_naming_an_input_is_refused(tmp_path):
    source = tmp_path / "storm.mcap"
    source.write_bytes(b"input")
    for alias in (source, tmp_path / "." / "storm.mcap", tmp_path / "sub" / ".." / "storm.mcap"):
        (tmp_path / "sub").mkdir(exist_ok=True)
        with pytest.raises(files.FileInputError, match="--csv .* is an input of this command"):
            files.check_outputs({"--csv": alias}, [source])
    link = tmp_path / "link.mcap"
    link.symlink_to(source)
    with pytest.raises(files.FileInputError, match="would destroy it"):
        files.check_outputs({"--mcap": link}, [source])
    files.check_outputs({"--csv": tmp_path / "out.csv", "--mcap": None}, [source])
    assert source.read_bytes() == b"input"


def test_two_outputs_naming_one_file_are_refused(tmp_path):
    with pytest.raises(files.FileInputError, match="--mcap and --csv name the same file"):
        files.check_outputs({"--csv": tmp_path / "x", "--mcap": tmp_path / "x"}, [])


@pytest.mark.parametrize("option", ["--csv", "--mcap"])
def test_replay_refuses_to_overwrite_its_own_bag(tmp_path, model_path, option):
    bag = tmp_path / "victim.mcap"
    shutil.copy(Path(__file__).resolve().parents[1] / "bags" / "storm.mcap", bag)
    before = bag.read_bytes()
    result = subprocess.run([sys.executable, "-m", "cable_gallop_ros.cli", "replay", str(bag),
                             "--model", str(model_path), option, str(bag)],
                            capture_output=True, text=True, timeout=60, check=False)
    assert result.returncode == 2 and "would destroy it" in result.stderr, result.stderr
    assert bag.read_bytes() == before


def test_precompute_refuses_to_write_over_its_cable_file(tmp_path):
    repo = Path(__file__).resolve().parents[1]
    cable = tmp_path / "cables" / "seed_2c.yaml"
    shutil.copytree(repo / "config", tmp_path, dirs_exist_ok=True)
    before = cable.read_bytes()
    result = subprocess.run([sys.executable, "-m", "cable_gallop_ros.cli", "precompute",
                             str(cable), "-o", str(cable)],
                            capture_output=True, text=True, timeout=60, check=False)
    assert result.returncode == 2 and "would destroy it" in result.stderr, result.stderr
    assert cable.read_bytes() == before
