"""The ``skintouch`` command as a user runs it: exit codes, one-line errors, the summary."""

from __future__ import annotations

import hashlib
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from conftest import StageBuilder
from skintouch.cli import EXIT_INPUT, EXIT_OK, EXIT_OUTPUT, EXIT_USAGE, main
from test_simulate import press_scene


@pytest.fixture
def shot(builder: StageBuilder) -> Path:
    return press_scene(builder)


def test_simulate_prints_the_summary_and_writes_both_layers(shot: Path, tmp_path: Path, capsys):
    out, root = tmp_path / "touch.usdc", tmp_path / "touched.usda"
    assert main(["simulate", str(shot), "-o", str(out), "--root", str(root)]) == EXIT_OK
    printed = capsys.readouterr().out
    assert "/World/Plate: touched" in printed and "frames    1..20" in printed
    assert "(60.000 mm)" in printed  # lengths also in millimetres
    assert out.read_bytes()[:8] == b"PXR-USDC" and root.read_text().startswith("#usda")


@pytest.mark.parametrize(
    ("args", "code", "message"),
    [
        (["--frames", "5:1"], EXIT_USAGE, "reversed"),
        (["--frames", "1-5"], EXIT_USAGE, "START:END"),
        (["--substep-length", "-0.1"], EXIT_USAGE, "--substep-length is -0.1"),
        (["--substep-length", "nan"], EXIT_USAGE, "fraction of the region radius"),
        (["-o", "{shot}"], EXIT_OUTPUT, "never modifies"),
        (["-o", "{tmp}/missing/out.usdc"], EXIT_OUTPUT, "does not exist"),
        (["-o", "{tmp}/out.abc"], EXIT_OUTPUT, "unsupported extension"),
    ],
)
def test_bad_arguments_fail_with_one_line_and_leave_the_input(
    shot: Path, tmp_path: Path, capsys, args, code, message
):
    digest = hashlib.sha256(shot.read_bytes()).hexdigest()
    argv = ["simulate", str(shot)]
    if "-o" not in args:
        argv += ["-o", str(tmp_path / "out.usdc")]
    argv += [a.format(shot=shot, tmp=tmp_path) for a in args]
    if code == EXIT_USAGE:
        with pytest.raises(SystemExit) as exit_info:
            main(argv)
        assert exit_info.value.code == code
    else:
        assert main(argv) == code
    err = capsys.readouterr().err.strip().splitlines()
    assert message in err[-1]
    assert hashlib.sha256(shot.read_bytes()).hexdigest() == digest


def test_a_missing_or_broken_input_is_an_input_error(tmp_path: Path, capsys):
    assert main(["simulate", str(tmp_path / "nope.usda"), "-o", str(tmp_path / "o.usdc")]) == (
        EXIT_INPUT
    )
    assert "nope.usda" in capsys.readouterr().err
    broken = tmp_path / "broken.usda"
    broken.write_text("#usda 1.0\nthis is not usd\n")
    assert main(["simulate", str(broken), "-o", str(tmp_path / "o.usdc")]) == EXIT_INPUT
    err = capsys.readouterr().err
    assert "broken.usda" in err and "Traceback" not in err


def test_the_console_script_runs_and_prints_the_plugin_path(tmp_path: Path):
    script = shutil.which("skintouch", path=str(Path(sys.executable).parent))
    assert script is not None, "the skintouch console script is installed beside python"
    result = subprocess.run([script, "plugin-path"], capture_output=True, text=True, check=True)
    folder = Path(result.stdout.strip())
    assert (folder / "plugInfo.json").is_file() and (folder / "generatedSchema.usda").is_file()


def test_a_mismatch_between_our_python_and_the_engine_is_an_internal_error(
    shot: Path, tmp_path: Path, capsys, monkeypatch
):
    """Arrays that do not match the engine's scene are skintouch's bug, not the input's: the
    engine's shape error is ``skintouch.InternalError`` and the command exits 1 (not 3, bad
    input), says it is a bug, and writes nothing. The mismatch is made for real: the run is
    handed an engine scene that lacks the shot's mesh."""
    import skintouch
    from skintouch import _engine
    from skintouch.cli import EXIT_INTERNAL

    with pytest.raises(skintouch.InternalError, match="point arrays for 0 meshes"):
        _engine.Scene().step(1 / 24, [np.zeros((3, 3), np.float32)], np.zeros((0, 4, 4)), [])
    run = sys.modules["skintouch.simulate"]  # the module (skintouch.simulate is the function)
    monkeypatch.setattr(run, "build_scene", lambda shot, quality: _engine.Scene())
    out = tmp_path / "touch.usdc"
    assert main(["simulate", str(shot), "-o", str(out)]) == EXIT_INTERNAL
    err = capsys.readouterr().err.strip()
    assert err.startswith("skintouch: internal error: InternalError: step: 2 point arrays")
    assert "this is a bug in skintouch" in err
    assert not out.exists()
