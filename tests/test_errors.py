"""Bad input, as a user meets it on the command line (issue 6).

Every case runs ``skintouch simulate`` (and, for bad input, ``skintouch check``) on a real
stage in ``tmp_path`` beside an earlier output, and asserts the exit code, the one line that
names the prim and the attribute (and the file or the time where it matters), that nothing
printed is a traceback, and that every file in the folder, the input and the earlier output
included, is byte-identical afterwards, with nothing new beside them.

Most runs call :func:`skintouch.cli.main` in this process; the console script itself runs in
subprocesses for a few cases, and Ctrl-C is sent to the CLI in a child process once it says it
is inside the frames.
"""

from __future__ import annotations

import signal
import struct
import subprocess
import sys
import textwrap
import threading
import time
import zlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from pxr import Gf, Sdf, Usd, UsdGeom, UsdPhysics, UsdValidation, Vt

from conftest import StageBuilder
from skintouch import validate
from skintouch.cli import EXIT_INPUT, EXIT_INTERRUPTED, EXIT_OK, EXIT_OUTPUT, EXIT_USAGE, main
from skintouch.layer import temporary_folder
from skintouch.stage import Shot

PLATE = "/World/Plate"
PREVIOUS = b"an earlier result of the pipeline, which must survive byte for byte\n"


# --- the shot, the runs, and what must not change -----------------------------------------------


def touch_shot(builder: StageBuilder, mutate: Callable[[Usd.Stage], None] | None = None) -> Path:
    """``shot.usda``, frames 1-5: an elastic 8x2-quad grid at /World/Plate (x in [0, 2],
    z = 0, 27 points) that a sphere (r 0.2) at x = 1 presses 0.1 deep by frame 5; then
    ``mutate`` breaks it."""
    stage = builder.new_stage()
    world = UsdGeom.Xform.Define(stage, "/World")
    plate = builder.grid_mesh(stage, PLATE)
    plate.GetPrim().GetAttribute("skintouch:regionRadius").Set(0.5)
    builder.collider(
        stage, "/World/Ball", "sphere", translations={1: (1.0, 0.0, 0.5), 5: (1.0, 0.0, 0.1)}
    )
    stage.SetDefaultPrim(world.GetPrim())
    if mutate is not None:
        mutate(stage)
    return builder.save(stage)


@dataclass(frozen=True)
class Run:
    code: int
    out: str
    err: str


def cli(capsys: pytest.CaptureFixture[str], *argv: object) -> Run:
    """``skintouch ARGV`` in this process: its exit code and what it printed."""
    try:
        code = main([str(a) for a in argv])
    except SystemExit as exit_info:  # argparse's usage errors
        code = int(exit_info.code or 0)
    printed = capsys.readouterr()
    return Run(code, printed.out, printed.err)


def console(*argv: object, timeout: float = 120.0) -> Run:
    """The installed ``skintouch`` entry point in a subprocess."""
    result = subprocess.run(
        [sys.executable, "-m", "skintouch.cli", *map(str, argv)],
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    return Run(result.returncode, result.stdout, result.stderr)


def snapshot(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` (hidden ones too), by relative path."""
    return {
        str(path.relative_to(folder)): path.read_bytes()
        for path in sorted(folder.rglob("*"))
        if path.is_file()
    }


def earlier_output(folder: Path, name: str = "touch.usdc") -> Path:
    path = folder / name
    path.write_bytes(PREVIOUS)
    return path


def assert_one_line_error(run: Run, code: int, *names: str) -> str:
    """The run failed with ``code`` and exactly one line on stderr naming all of ``names``."""
    assert run.code == code, run
    assert "Traceback" not in run.err + run.out
    lines = run.err.strip().splitlines()
    assert len(lines) == 1, run.err
    assert lines[0].startswith("skintouch: error: "), lines[0]
    for name in names:
        assert name in lines[0], (name, lines[0])
    return lines[0]


# --- breaking the shot ------------------------------------------------------------------------


def _plate(stage: Usd.Stage) -> Usd.Prim:
    return stage.GetPrimAtPath(PLATE)


def _author(name: str, type_name: str, value: object, time_code: float | None = None):
    """A mutation authoring ``name`` on the plate (through Sdf for the default, as a
    hand-written file may have any value)."""

    def mutate(stage: Usd.Stage) -> None:
        prim_spec = stage.GetRootLayer().GetPrimAtPath(PLATE)
        type_ = getattr(Sdf.ValueTypeNames, type_name)
        spec = prim_spec.attributes.get(name) or Sdf.AttributeSpec(prim_spec, name, type_)
        if time_code is None:
            spec.default = value
        else:
            stage.GetRootLayer().SetTimeSample(spec.path, time_code, value)

    return mutate


def _points(problem: str, time_code: float | None = None):
    def mutate(stage: Usd.Stage) -> None:
        attr = UsdGeom.Mesh(_plate(stage)).GetPointsAttr()
        points = np.array(attr.Get(), dtype=np.float32)
        if time_code is not None:  # finite samples at every frame, but this one
            for t in range(1, 6):
                attr.Set(Vt.Vec3fArray.FromNumpy(points), float(t))
        if problem == "empty":
            points = points[:0]
        else:
            points[4, 2] = {"nan": np.nan, "inf": np.inf}[problem]
        attr.Set(
            Vt.Vec3fArray.FromNumpy(points),
            Usd.TimeCode.Default() if time_code is None else time_code,
        )

    return mutate


def _indices(last: int):
    def mutate(stage: Usd.Stage) -> None:
        attr = UsdGeom.Mesh(_plate(stage)).GetFaceVertexIndicesAttr()
        attr.Set([*list(attr.Get())[:-1], last])

    return mutate


def _primvar_elasticity(interpolation: str, count: int, value: float = 0.5):
    def mutate(stage: Usd.Stage) -> None:
        UsdGeom.PrimvarsAPI(_plate(stage)).CreatePrimvar(
            "skintouch:elasticity", Sdf.ValueTypeNames.FloatArray, interpolation
        ).Set(Vt.FloatArray([value] * count))

    return mutate


def _remove_api(stage: Usd.Stage) -> None:
    _plate(stage).RemoveAPI("SkinTouchElasticAPI")


def _api_on_xform(stage: Usd.Stage) -> None:
    hand = UsdGeom.Xform.Define(stage, "/World/Hand").GetPrim()
    hand.ApplyAPI("SkinTouchElasticAPI")


def _texture(asset: str, attribute: str = "skintouch:elasticityTexture"):
    def mutate(stage: Usd.Stage) -> None:
        _plate(stage).CreateAttribute(attribute, Sdf.ValueTypeNames.Asset).Set(asset)

    return mutate


def _grey_texture(folder: Path) -> None:
    write_png(folder / "grey.png", np.full((4, 4), 128, np.uint8))


def _color(folder: Path, **assets: str):
    """SkinTouchColorAPI on the plate with three 4x4 textures (``assets`` overrides them:
    attribute name without ``skintouch:`` -> asset path, "" leaves it unset)."""
    for name, grey in (("base", 200), ("contact", 230), ("surround", 150)):
        write_png(folder / f"{name}.png", np.full((4, 4), grey, np.uint8))

    def mutate(stage: Usd.Stage) -> None:
        prim = _plate(stage)
        prim.ApplyAPI("SkinTouchColorAPI")
        for name in ("baseTexture", "contactTexture", "surroundTexture"):
            asset = assets.get(name, f"./{name.removesuffix('Texture')}.png")
            if asset:
                prim.CreateAttribute(f"skintouch:{name}", Sdf.ValueTypeNames.Asset).Set(asset)

    return mutate


def _both(*mutations: Callable[[Usd.Stage], None]):
    def mutate(stage: Usd.Stage) -> None:
        for m in mutations:
            m(stage)

    return mutate


def _uv_count(count: int):
    def mutate(stage: Usd.Stage) -> None:
        primvar = UsdGeom.PrimvarsAPI(_plate(stage)).GetPrimvar("st")
        primvar.Set(Vt.Vec2fArray([Gf.Vec2f(0.5, 0.5)] * count))

    return mutate


def write_png(path: Path, pixels: np.ndarray) -> Path:
    """A PNG of ``pixels`` (H, W) or (H, W, C): uint8 or uint16, C = 1 grey, 2 grey + alpha,
    3 RGB, 4 RGBA, row 0 at the top. Written by hand, so every bit depth and channel count
    can be made (Pillow writes neither 16-bit RGB nor RGBA)."""
    a = np.asarray(pixels)
    a = a[:, :, None] if a.ndim == 2 else a
    height, width, channels = a.shape
    depth = 16 if a.dtype == np.uint16 else 8
    color_type = {1: 0, 2: 4, 3: 2, 4: 6}[channels]
    big_endian = a.astype(">u2" if depth == 16 else "u1")
    raw = b"".join(b"\0" + big_endian[y].tobytes() for y in range(height))

    def chunk(kind: bytes, data: bytes) -> bytes:
        crc = zlib.crc32(kind + data)
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", crc)

    header = struct.pack(">IIBBBBB", width, height, depth, color_type, 0, 0, 0)
    path.write_bytes(
        b"\x89PNG\r\n\x1a\n"
        + chunk(b"IHDR", header)
        + chunk(b"IDAT", zlib.compress(raw))
        + chunk(b"IEND", b"")
    )
    return path


# (mutation, or a function of the folder returning one; the strings the line must name)
INPUT_CASES = [
    pytest.param(_remove_api, ["shot.usda", "SkinTouchElasticAPI"], id="no-elastic-mesh"),
    pytest.param(_api_on_xform, ["/World/Hand", "SkinTouchElasticAPI", "Mesh"], id="api-on-xform"),
    pytest.param(_points("empty"), [PLATE, "points", "empty"], id="empty-mesh"),
    pytest.param(
        _author("faceVertexCounts", "IntArray", Vt.IntArray()),
        [PLATE, "faceVertexCounts", "empty"],
        id="mesh-without-faces",
    ),
    pytest.param(_points("nan"), [PLATE, "points[4]", "nan"], id="nan-point"),
    pytest.param(_points("inf"), [PLATE, "points[4]", "inf"], id="inf-point"),
    pytest.param(
        _points("inf", time_code=3.0), [PLATE, "points[4]", "inf", "at time 3"], id="inf-at-time-3"
    ),
    pytest.param(_indices(27), [PLATE, "faceVertexIndices", "[0, 26]"], id="index-too-large"),
    pytest.param(_indices(-1), [PLATE, "faceVertexIndices", "[0, 26]"], id="index-negative"),
    pytest.param(
        _author("faceVertexCounts", "IntArray", Vt.IntArray([4] * 15 + [5])),
        [PLATE, "faceVertexCounts", "faceVertexIndices"],
        id="counts-do-not-match-indices",
    ),
    pytest.param(
        _primvar_elasticity("vertex", 5),
        [PLATE, "primvars:skintouch:elasticity", "5 values", "27 points"],
        id="elasticity-primvar-wrong-length",
    ),
    pytest.param(
        _primvar_elasticity("uniform", 16),
        [PLATE, "primvars:skintouch:elasticity", "'uniform'", "'vertex'"],
        id="elasticity-primvar-uniform",
    ),
    pytest.param(
        _primvar_elasticity("constant", 1),
        [PLATE, "primvars:skintouch:elasticity", "'constant'"],
        id="elasticity-primvar-constant",
    ),
    pytest.param(
        _primvar_elasticity("vertex", 27, 1.5),
        [PLATE, "primvars:skintouch:elasticity", "[0, 1]"],
        id="elasticity-primvar-above-1",
    ),
    pytest.param(
        _author("skintouch:elasticity", "Float", 1.5),
        [PLATE, "skintouch:elasticity", "[0, 1]"],
        id="elasticity-above-1",
    ),
    pytest.param(
        _author("skintouch:elasticity", "Float", -0.25),
        [PLATE, "skintouch:elasticity", "[0, 1]"],
        id="elasticity-negative",
    ),
    pytest.param(
        _author("skintouch:elasticity", "Float", float("nan")),
        [PLATE, "skintouch:elasticity", "[0, 1]"],
        id="elasticity-nan",
    ),
    pytest.param(
        _author("skintouch:regionRadius", "Float", -1.0),
        [PLATE, "skintouch:regionRadius", ">= 0"],
        id="region-radius-negative",
    ),
    pytest.param(
        _author("skintouch:recoveryTime", "Float", -0.5),
        [PLATE, "skintouch:recoveryTime", ">= 0"],
        id="recovery-time-negative",
    ),
    pytest.param(
        _author("skintouch:recoveryTime", "Float", float("inf")),
        [PLATE, "skintouch:recoveryTime", ">= 0"],
        id="recovery-time-infinite",
    ),
    pytest.param(
        _author("skintouch:intersectionScale", "Float", -1.0),
        [PLATE, "skintouch:intersectionScale", "in [0, 10]"],
        id="intersection-scale-negative",
    ),
    pytest.param(
        _author("skintouch:intersectionScale", "Float", 50.0),
        [PLATE, "skintouch:intersectionScale", "50", "in [0, 10]"],
        id="intersection-scale-too-large",
    ),
    pytest.param(
        _author("skintouch:recoveryTime", "String", "slow"),
        [PLATE, "skintouch:recoveryTime", "'slow'", "float"],
        id="recovery-time-a-string",
    ),
    *(
        pytest.param(
            lambda folder, name=name: _both(
                _color(folder), _author(f"skintouch:{name}", "Float", -1.0)
            ),
            [PLATE, f"skintouch:{name}", ">= 0"],
            id=f"{name}-negative",
        )
        for name in (
            "contactRadius",
            "surroundRadius",
            "peakDepth",
            "holdTime",
            "fadeTime",
            "returnTime",
        )
    ),
    pytest.param(
        _author("skintouch:contactMode", "Token", "poke"),
        [PLATE, "skintouch:contactMode", "'poke'", "'push' or 'slide'"],
        id="unknown-contact-mode",
    ),
    pytest.param(
        _author("skintouch:regionMode", "Token", "nearby"),
        [PLATE, "skintouch:regionMode", "'nearby'", "'geodesic'"],
        id="unknown-region-mode",
    ),
    pytest.param(
        _texture("./nope.png"),
        [PLATE, "skintouch:elasticityTexture", "nope.png", "does not resolve"],
        id="texture-missing",
    ),
    pytest.param(
        lambda folder: ((folder / "folder.png").mkdir(), _texture("./folder.png"))[1],
        [PLATE, "skintouch:elasticityTexture", "folder.png"],
        id="texture-unreadable",
    ),
    pytest.param(
        lambda folder: (
            (folder / "notes.png").write_text("not an image\n"),
            _texture("./notes.png"),
        )[1],
        [PLATE, "skintouch:elasticityTexture", "notes.png", "not a readable image"],
        id="texture-not-an-image",
    ),
    pytest.param(
        lambda folder: ((folder / "empty.png").write_bytes(b""), _texture("./empty.png"))[1],
        [PLATE, "skintouch:elasticityTexture", "empty.png"],
        id="texture-empty-file",
    ),
    pytest.param(
        lambda folder: (
            (folder / "notes.png").write_text("not an image\n"),
            _color(folder, contactTexture="./notes.png"),
        )[1],
        [PLATE, "skintouch:contactTexture", "notes.png", "not a readable image"],
        id="color-texture-not-an-image",
    ),
    pytest.param(
        lambda folder: _color(folder, surroundTexture="./nope.png"),
        [PLATE, "skintouch:surroundTexture", "nope.png"],
        id="color-texture-missing",
    ),
    pytest.param(
        lambda folder: _color(folder, baseTexture=""),
        [PLATE, "skintouch:baseTexture", "not set"],
        id="color-texture-not-set",
    ),
    pytest.param(
        lambda folder: (
            _grey_texture(folder),
            _both(_texture("./grey.png"), _author("skintouch:uvPrimvar", "Token", "uvMap")),
        )[1],
        [PLATE, "skintouch:elasticityTexture", "primvars:uvMap", "skintouch:uvPrimvar"],
        id="texture-without-uvs",
    ),
    pytest.param(
        lambda folder: (_grey_texture(folder), _both(_texture("./grey.png"), _uv_count(5)))[1],
        [PLATE, "primvars:st", "5 values", "27, 'vertex'"],
        id="texture-uvs-wrong-length",
    ),
    pytest.param(
        lambda folder: _both(_color(folder), _uv_count(5)),
        [PLATE, "primvars:st", "5 values", "27, 'vertex'"],
        id="color-texture-uvs-wrong-length",
    ),
]


def _build(builder: StageBuilder, mutation) -> Path:
    if mutation.__code__.co_varnames[:1] == ("folder",):
        mutation = mutation(builder.folder)
    return touch_shot(builder, mutation)


@pytest.mark.parametrize(("mutation", "names"), INPUT_CASES)
def test_bad_input_fails_in_one_line_and_loses_nothing(
    builder: StageBuilder, tmp_path: Path, capsys, mutation, names: list[str]
) -> None:
    shot = _build(builder, mutation)
    output = earlier_output(tmp_path)
    before = snapshot(tmp_path)

    run = cli(capsys, "simulate", shot, "-o", output, "--root", tmp_path / "root.usda")

    assert_one_line_error(run, EXIT_INPUT, *names)
    assert snapshot(tmp_path) == before


@pytest.mark.parametrize(("mutation", "names"), INPUT_CASES)
def test_check_reports_bad_input_in_one_line(
    builder: StageBuilder, tmp_path: Path, capsys, mutation, names: list[str]
) -> None:
    shot = _build(builder, mutation)
    before = snapshot(tmp_path)

    run = cli(capsys, "check", shot)

    assert run.code == EXIT_INPUT, run
    assert "Traceback" not in run.out + run.err
    errors = [line for line in run.out.splitlines() if line.startswith("error: ")]
    assert any(all(name in line for name in names) for line in errors), (names, run.out)
    assert snapshot(tmp_path) == before


@pytest.mark.parametrize(
    ("make", "names"),
    [
        pytest.param(
            lambda folder: folder / "nope.usda", ["nope.usda", "no such file"], id="missing"
        ),
        pytest.param(
            lambda folder: (
                folder / "broken.usda",
                (folder / "broken.usda").write_text("#usda 1.0\nnot usd\n"),
            )[0],
            ["broken.usda", "cannot open it as a USD stage"],
            id="not-a-stage",
        ),
        pytest.param(
            lambda folder: (folder / "notes.txt", (folder / "notes.txt").write_text("hello\n"))[0],
            ["notes.txt", "cannot open it as a USD stage"],
            id="not-a-usd-file",
        ),
        pytest.param(
            lambda folder: (
                folder / "image.usdc",
                write_png(folder / "image.usdc", np.zeros((2, 2), np.uint8)),
            )[0],
            ["image.usdc", "cannot open it as a USD stage"],
            id="png-named-usdc",
        ),
        pytest.param(
            lambda folder: (folder / "folder.usda", (folder / "folder.usda").mkdir())[0],
            ["folder.usda"],
            id="a-folder",
        ),
    ],
)
def test_an_input_that_is_not_a_stage_fails_in_one_line(
    tmp_path: Path, capsys, make, names: list[str]
) -> None:
    shot = make(tmp_path)
    output = earlier_output(tmp_path)
    before = snapshot(tmp_path)

    assert_one_line_error(cli(capsys, "simulate", shot, "-o", output), EXIT_INPUT, *names)
    assert_one_line_error(cli(capsys, "check", shot), EXIT_INPUT, *names)
    assert snapshot(tmp_path) == before


def test_the_console_script_fails_in_one_line_without_a_traceback(
    builder: StageBuilder, tmp_path: Path
) -> None:
    shot = touch_shot(builder, _indices(99))
    output = earlier_output(tmp_path)
    before = snapshot(tmp_path)

    for run in (
        console("simulate", shot, "-o", output),
        console("check", shot),
        console("simulate", tmp_path / "nope.usda", "-o", output),
    ):
        assert run.code == EXIT_INPUT, run
        assert "Traceback" not in run.err and "panicked" not in run.err
    assert snapshot(tmp_path) == before


# --- bad arguments and outputs ----------------------------------------------------------------


@pytest.mark.parametrize(
    ("frames", "message"),
    [
        ("", "START:END"),
        ("5:1", "reversed"),
        (":", "numbers"),
        ("1:", "numbers"),
        ("a:b", "numbers"),
        ("1:2:3", "START:END"),
        ("7", "START:END"),
        ("nan:5", "finite"),
        ("1:inf", "finite"),
    ],
)
def test_an_empty_or_reversed_frame_range_is_a_usage_error(
    builder: StageBuilder, tmp_path: Path, capsys, frames: str, message: str
) -> None:
    shot = touch_shot(builder)
    output = earlier_output(tmp_path)
    before = snapshot(tmp_path)

    run = cli(capsys, "simulate", shot, "-o", output, "--frames", frames)

    assert run.code == EXIT_USAGE
    assert "Traceback" not in run.err
    last = run.err.strip().splitlines()[-1]
    assert "--frames" in last and message in last, last
    assert snapshot(tmp_path) == before


def _sublayered_shot(builder: StageBuilder) -> Path:
    """shot.usda sublayers anim.usda, which holds the ball."""
    shot = touch_shot(builder)
    anim = Sdf.Layer.CreateNew(str(builder.folder / "anim.usda"))
    anim.Save()
    layer = Sdf.Layer.FindOrOpen(str(shot))
    layer.subLayerPaths.append("./anim.usda")
    layer.Save()
    return shot


@pytest.mark.parametrize(
    ("output", "root", "names"),
    [
        pytest.param("shot.usda", None, ["shot.usda", "never modifies"], id="the-input"),
        pytest.param("anim.usda", None, ["anim.usda", "part of the input"], id="a-sublayer"),
        pytest.param("missing/touch.usdc", None, ["missing", "does not exist"], id="no-folder"),
        pytest.param(
            "shot.usda/touch.usdc", None, ["shot.usda", "does not exist"], id="under-a-file"
        ),
        pytest.param("folder.usdc", None, ["folder.usdc", "is a folder"], id="a-folder"),
        pytest.param("touch.abc", None, ["touch.abc", "unsupported extension"], id="extension"),
        pytest.param("touch.usdc", "touch.usdc", ["touch.usdc", "root layer"], id="root-is-output"),
        pytest.param(
            "touch.usdc", "shot.usda", ["shot.usda", "never modifies"], id="root-is-input"
        ),
        pytest.param(
            "touch.usdc", "nowhere/r.usda", ["nowhere", "does not exist"], id="root-folder"
        ),
    ],
)
def test_an_output_that_cannot_be_written_fails_in_one_line(
    builder: StageBuilder, tmp_path: Path, capsys, output: str, root: str | None, names
) -> None:
    shot = _sublayered_shot(builder)
    (tmp_path / "folder.usdc").mkdir()
    earlier_output(tmp_path)
    before = snapshot(tmp_path)

    argv = ["simulate", shot, "-o", tmp_path / output]
    run = cli(capsys, *argv, *(["--root", tmp_path / root] if root else []))

    assert_one_line_error(run, EXIT_OUTPUT, *names)
    assert snapshot(tmp_path) == before


def test_a_write_that_fails_at_the_end_leaves_the_earlier_output(
    builder: StageBuilder, tmp_path: Path, capsys
) -> None:
    """The checks before simulating pass, the export at the end fails half way (usd-core has
    written its own temporary file and cannot rename it): nothing is left behind."""
    shot = touch_shot(builder)
    output = earlier_output(tmp_path)
    (temporary_folder(output) / "touch.usdc").mkdir(parents=True)  # where the export goes
    before = snapshot(tmp_path)

    run = cli(capsys, "simulate", shot, "-o", output)

    assert_one_line_error(run, EXIT_OUTPUT, str(output), "could not write")
    assert snapshot(tmp_path) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["shot.usda", "touch.usdc"]


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs a folder nobody can write")
def test_an_unwritable_folder_fails_in_one_line(builder: StageBuilder, tmp_path: Path, capsys):
    shot = touch_shot(builder)
    before = snapshot(tmp_path)

    run = cli(capsys, "simulate", shot, "-o", "/proc/touch.usdc")

    assert_one_line_error(run, EXIT_OUTPUT, "/proc/touch.usdc")
    assert snapshot(tmp_path) == before


# --- what must work, with a warning or without ------------------------------------------------


def _disc(stage: Usd.Stage) -> None:
    """Replace the plate by a disc of non-triangles: a 12-gon ringed by 12 quads, the ball
    pressing the ring at (1, 0)."""
    stage.RemovePrim(PLATE)
    angles = np.arange(12) * (2 * np.pi / 12)
    ring = np.stack([np.cos(angles), np.sin(angles), np.zeros(12)], axis=1)
    points = np.concatenate([ring * 0.9, ring * 1.1]).astype(np.float32)
    counts = [12] + [4] * 12
    indices = list(range(12))
    for k in range(12):
        n = (k + 1) % 12
        indices += [k, 12 + k, 12 + n, n]
    mesh = UsdGeom.Mesh.Define(stage, PLATE)
    mesh.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(points))
    mesh.CreateFaceVertexCountsAttr(counts)
    mesh.CreateFaceVertexIndicesAttr(indices)
    mesh.GetPrim().ApplyAPI("SkinTouchElasticAPI")
    mesh.GetPrim().GetAttribute("skintouch:regionRadius").Set(0.5)


def test_polygons_that_are_not_triangles_are_triangulated(
    builder: StageBuilder, tmp_path: Path, capsys
) -> None:
    shot = touch_shot(builder, _disc)
    output = earlier_output(tmp_path)
    shot_bytes = shot.read_bytes()

    run = cli(capsys, "simulate", shot, "-o", output)

    assert run.code == EXIT_OK, run
    assert f"{PLATE}: touched" in run.out
    assert output.read_bytes()[:8] == b"PXR-USDC"
    assert shot.read_bytes() == shot_bytes
    assert sorted(p.name for p in tmp_path.iterdir()) == ["shot.usda", "touch.usdc"]
    assert cli(capsys, "check", shot).code == EXIT_OK


LUMA = np.array([0.2126, 0.7152, 0.0722])


@pytest.mark.parametrize(
    ("pixel", "k"),
    [
        pytest.param(np.uint16(20000), 20000 / 65535, id="16-bit-grey"),
        pytest.param(np.array([20000, 9000], np.uint16), 20000 / 65535, id="16-bit-grey-alpha"),
        pytest.param(
            np.array([200, 100, 50, 0], np.uint8), LUMA @ [200, 100, 50] / 255, id="8-bit-rgba"
        ),
        pytest.param(
            np.array([40000, 20000, 1000], np.uint16),
            LUMA @ [40000, 20000, 1000] / 65535,
            id="16-bit-rgb",
        ),
        pytest.param(
            np.array([40000, 20000, 1000, 0], np.uint16),
            LUMA @ [40000, 20000, 1000] / 65535,
            id="16-bit-rgba",
        ),
    ],
)
def test_16_bit_and_rgba_textures_are_read_exactly(
    builder: StageBuilder, tmp_path: Path, capsys, pixel: np.ndarray, k: float
) -> None:
    """A uniform image: bilinear lookups give exactly the texel, at full precision (an 8-bit
    reading of the 16-bit ones would be off by up to 2e-3) and with alpha ignored."""
    pixels = np.broadcast_to(np.asarray(pixel), (4, 4, *np.shape(pixel)))
    write_png(tmp_path / "k.png", pixels)
    shot = touch_shot(builder, _texture("./k.png"))
    output = earlier_output(tmp_path)

    run = cli(capsys, "simulate", shot, "-o", output)

    assert run.code == EXIT_OK, run
    assert output.read_bytes() != PREVIOUS
    elasticity = Shot(shot).elastic_meshes[0].elasticity
    np.testing.assert_allclose(elasticity, np.full(27, k, np.float32), atol=2e-6)


@pytest.mark.parametrize(
    ("pixel", "rgb"),
    [
        pytest.param(np.uint16(20000), [20000 / 65535] * 3, id="16-bit-grey"),
        pytest.param(
            np.array([200, 100, 50, 0], np.uint8), np.divide([200, 100, 50], 255), id="8-bit-rgba"
        ),
        pytest.param(
            np.array([40000, 20000, 1000, 0], np.uint16),
            np.divide([40000, 20000, 1000], 65535),
            id="16-bit-rgba",
        ),
    ],
)
def test_16_bit_and_rgba_colour_textures_are_read_exactly(
    builder: StageBuilder, tmp_path: Path, capsys, pixel: np.ndarray, rgb: list[float]
) -> None:
    """The colour textures go through the engine's RGB sampler: the stored values at full
    precision, alpha ignored; and a shot using them simulates."""
    from skintouch import _engine

    pixels = np.broadcast_to(np.asarray(pixel), (4, 4, *np.shape(pixel)))
    write_png(tmp_path / "wide.png", pixels)
    uv = np.array([[0.1, 0.2], [0.5, 0.5], [0.9, 0.7]], np.float32)
    sampled, info = _engine.sample_texture_rgb_bilinear(str(tmp_path / "wide.png"), uv)
    np.testing.assert_allclose(sampled, np.tile(np.float32(rgb), (3, 1)), atol=2e-6)
    assert info == ((4, 4), "sRGB")  # the decoder's size and colour space, not the name's

    shot = touch_shot(builder, _color(tmp_path, contactTexture="./wide.png"))
    run = cli(capsys, "simulate", shot, "-o", tmp_path / "touch.usdc")
    assert run.code == EXIT_OK, run


def _plane_collider(stage: Usd.Stage) -> None:
    floor = UsdGeom.Plane.Define(stage, "/World/Floor")
    UsdPhysics.CollisionAPI.Apply(floor.GetPrim())


def _ball_far_away(stage: Usd.Stage) -> None:
    UsdGeom.Xformable(stage.GetPrimAtPath("/World/Ball")).ClearXformOpOrder()
    UsdGeom.Xformable(stage.GetPrimAtPath("/World/Ball")).AddTranslateOp(opSuffix="far").Set(
        Gf.Vec3d(0.0, 0.0, 10.0)
    )


@pytest.mark.parametrize(
    ("mutation", "names"),
    [
        pytest.param(
            _plane_collider, ["/World/Floor", "Plane", "skipped"], id="unsupported-collider"
        ),
        pytest.param(_ball_far_away, [PLATE, "no collider touches it", "1..5"], id="no-contact"),
        pytest.param(
            lambda folder: (
                write_png(folder / "tiny.png", np.full((1, 1), 128, np.uint8)),
                _texture("./tiny.png"),
            )[1],
            [PLATE, "skintouch:elasticityTexture", "tiny.png", "1x1", "2x2"],
            id="texture-1x1",
        ),
        pytest.param(
            lambda folder: (
                write_png(folder / "strip.png", np.full((1, 8, 3), 128, np.uint8)),
                _color(folder, surroundTexture="./strip.png"),
            )[1],
            [PLATE, "skintouch:surroundTexture", "strip.png", "8x1", "2x2"],
            id="color-texture-8x1",
        ),
    ],
)
def test_warnings_are_logged_summarised_and_do_not_fail_the_run(
    builder: StageBuilder, tmp_path: Path, capsys, caplog, mutation, names: list[str]
) -> None:
    shot = _build(builder, mutation)
    output = earlier_output(tmp_path)

    with caplog.at_level("WARNING", logger="skintouch"):
        run = cli(capsys, "simulate", shot, "-o", output)

    assert run.code == EXIT_OK, run
    assert output.read_bytes() != PREVIOUS
    summary = [line for line in run.out.splitlines() if line.startswith("warning ")]
    assert any(all(name in line for name in names) for line in summary), run.out
    logged = [r.getMessage() for r in caplog.records if r.levelname == "WARNING"]
    assert any(all(name in message for name in names) for message in logged), logged
    assert sorted(p.name for p in tmp_path.iterdir() if p.suffix != ".png") == [
        "shot.usda",
        "touch.usdc",
    ]

    checked = cli(capsys, "check", shot)
    assert checked.code == EXIT_OK, checked
    if mutation is not _ball_far_away:  # check does not simulate: it cannot know of contact
        assert any(
            line.startswith("warning: ") and all(name in line for name in names)
            for line in checked.out.splitlines()
        ), checked.out


def test_the_console_script_prints_warnings_on_stderr_and_in_the_summary(
    builder: StageBuilder, tmp_path: Path
) -> None:
    shot = touch_shot(builder, _plane_collider)

    run = console("simulate", shot, "-o", tmp_path / "touch.usdc")

    assert run.code == EXIT_OK, run
    assert "skintouch: WARNING: /World/Floor: Plane colliders are not supported" in run.err
    assert "warning   /World/Floor: Plane colliders are not supported" in run.out


# --- Ctrl-C -----------------------------------------------------------------------------------


def _long_shot(builder: StageBuilder) -> Path:
    """A fine plate (200 x 200 quads) under a ball that rolls across it for 5000 frames:
    long enough to be still running when it is interrupted."""
    stage = builder.new_stage(start=1, end=5000)
    world = UsdGeom.Xform.Define(stage, "/World")
    plate = builder.grid_mesh(stage, PLATE, cols=200, rows=200, length=2.0, width=2.0)
    plate.GetPrim().GetAttribute("skintouch:regionRadius").Set(0.3)
    builder.collider(
        stage, "/World/Ball", "sphere", translations={1: (0.0, 0.0, 0.1), 5000: (2.0, 0.0, 0.1)}
    )
    stage.SetDefaultPrim(world.GetPrim())
    return builder.save(stage)


#: The CLI in a child process that says on stdout when it is inside the frames: after the
#: third frame has come out of the engine (a hook on this process's own copy of the package).
_ANNOUNCING_CLI = textwrap.dedent(
    """
    import sys
    from skintouch import cli, pipeline

    frames = pipeline.EnginePipeline.frames

    def announced(self, times):
        for k, frame in enumerate(frames(self, times)):
            if k == 2:
                print("in the frames", flush=True)
            yield frame

    pipeline.EnginePipeline.frames = announced
    sys.exit(cli.main(sys.argv[1:]))
    """
)


def test_ctrl_c_stops_within_a_second_and_leaves_the_earlier_output(
    builder: StageBuilder, tmp_path: Path
) -> None:
    shot = _long_shot(builder)
    output = earlier_output(tmp_path)
    before = snapshot(tmp_path)
    process = subprocess.Popen(
        [sys.executable, "-c", _ANNOUNCING_CLI, "simulate", str(shot), "-o", str(output)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        # Started from a background job, a shell hands SIGINT down ignored, and Python then
        # installs no KeyboardInterrupt handler: give the child the default, as a terminal does.
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    # Nothing here waits on the clock but this: a child that never says it is in the frames
    # is killed after two minutes (and the test fails), rather than hanging the suite.
    watchdog = threading.Timer(120.0, process.kill)
    watchdog.start()
    try:
        assert process.stdout is not None
        said = process.stdout.readline()  # until the child says it or closes stdout
        assert said == "in the frames\n", (said, process.communicate(timeout=30))
        assert process.poll() is None, "the shot finished before it could be interrupted"
        sent = time.monotonic()
        process.send_signal(signal.SIGINT)
        out, err = process.communicate(timeout=30)
        stopped = time.monotonic() - sent
    finally:
        watchdog.cancel()
        if process.poll() is None:
            process.kill()
            process.wait()

    assert process.returncode == EXIT_INTERRUPTED, err
    assert stopped < 1.0, f"took {stopped:.2f} s to stop"
    assert "Traceback" not in err and "interrupted" in err, err
    assert out == "", "no summary: the run did not finish"
    assert snapshot(tmp_path) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["shot.usda", "touch.usdc"]


# --- the validators ---------------------------------------------------------------------------


def test_the_validators_are_registered_with_usd_core() -> None:
    validate.register()
    validate.register()  # idempotent
    registry = UsdValidation.ValidationRegistry()
    for name, schema in (
        (validate.ELASTIC_VALIDATOR, ["SkinTouchElasticAPI"]),
        (validate.COLOR_VALIDATOR, ["SkinTouchColorAPI"]),
        (validate.BLEND_VALIDATOR, []),
        (validate.LENGTHS_VALIDATOR, ["SkinTouchElasticAPI"]),
    ):
        metadata = registry.GetOrLoadValidatorByName(name).GetMetadata()
        assert list(metadata.GetSchemaTypes()) == schema
        assert metadata.isTimeDependent == (name != validate.LENGTHS_VALIDATOR)
        assert "skintouch" in metadata.GetKeywords()
    suite = registry.GetOrLoadValidatorSuiteByName(validate.SUITE)
    names = sorted(v.GetMetadata().name for v in suite.GetContainedValidators())
    assert names == sorted(
        [
            validate.ELASTIC_VALIDATOR,
            validate.COLOR_VALIDATOR,
            validate.BLEND_VALIDATOR,
            validate.LENGTHS_VALIDATOR,
        ]
    )


def test_a_clean_shot_passes_check_and_nothing_is_written(
    builder: StageBuilder, tmp_path: Path, capsys
) -> None:
    shot = touch_shot(builder)
    before = snapshot(tmp_path)

    run = cli(capsys, "check", shot)

    assert run.code == EXIT_OK, run
    assert run.out.strip().splitlines() == [f"{shot}: no errors, 0 warning(s)"]
    assert snapshot(tmp_path) == before
    assert validate.validate_stage(Usd.Stage.Open(str(shot))) == []


def test_every_time_sample_is_checked(builder: StageBuilder, capsys) -> None:
    shot = touch_shot(
        builder,
        _both(
            _author("skintouch:recoveryTime", "Float", 0.5, time_code=1.0),
            _author("skintouch:recoveryTime", "Float", -0.5, time_code=4.0),
        ),
    )

    problems = validate.validate_stage(Usd.Stage.Open(str(shot)), standard=False)

    assert [str(p) for p in problems] == [
        f"{PLATE}: skintouch:recoveryTime is -0.5 at time 4; author a finite value >= 0"
        f" [{validate.ELASTIC_VALIDATOR}]"
    ]
    assert (problems[0].prim, problems[0].attribute) == (PLATE, "skintouch:recoveryTime")
    run = cli(capsys, "check", shot)
    assert run.code == EXIT_INPUT and "skintouch:recoveryTime is -0.5 at time 4" in run.out


def test_every_problem_is_its_own_line(builder: StageBuilder, capsys) -> None:
    shot = touch_shot(
        builder,
        _both(
            _author("skintouch:elasticity", "Float", 2.0),
            _author("skintouch:regionRadius", "Float", -1.0),
            _author("skintouch:contactMode", "Token", "poke"),
        ),
    )

    run = cli(capsys, "check", shot)

    assert run.code == EXIT_INPUT
    errors = [line for line in run.out.splitlines() if line.startswith("error: ")]
    assert errors == [
        f"error: {PLATE}: skintouch:contactMode is 'poke'; use 'push' or 'slide'"
        f" [{validate.ELASTIC_VALIDATOR}]",
        f"error: {PLATE}: skintouch:elasticity is 2; author a finite value in [0, 1]"
        f" [{validate.ELASTIC_VALIDATOR}]",
        f"error: {PLATE}: skintouch:regionRadius is -1; author a finite value >= 0"
        f" [{validate.ELASTIC_VALIDATOR}]",
    ]


def _blend(weights: np.ndarray) -> Vt.Vec3fArray:
    return Vt.Vec3fArray.FromNumpy(np.asarray(weights, np.float32))


@pytest.mark.parametrize(
    ("row", "message"),
    [
        ([0.5, 0.6, 0.0], "[4] is (0.5, 0.6, 0), summing to 1.1"),
        ([1.2, -0.2, 0.0], "[4] is (1.2, -0.2, 0), summing to 1"),
        ([np.nan, 0.0, 1.0], "[4] is (nan, 0, 1)"),
        ([0.3, 0.3, 0.3], "summing to 0.9"),
    ],
)
def test_blend_weights_must_be_on_the_simplex_at_every_sample(
    builder: StageBuilder, row: list[float], message: str
) -> None:
    rest = np.tile(np.float32([1.0, 0.0, 0.0]), (27, 1))
    bad = rest.copy()
    bad[4] = row
    near = rest.copy()
    near[7] = [0.5, 0.25, 0.25 + 0.5e-4]  # within the tolerance

    def author(stage: Usd.Stage) -> None:
        attr = _plate(stage).CreateAttribute(
            "primvars:skintouch:blend", Sdf.ValueTypeNames.Float3Array
        )
        for t, weights in ((1.0, rest), (2.0, near), (3.0, bad), (4.0, bad), (5.0, rest)):
            attr.Set(_blend(weights), t)

    stage = Usd.Stage.Open(str(touch_shot(builder, author)))
    problems = validate.validate_stage(stage, standard=False)

    assert len(problems) == 1, problems
    (problem,) = problems
    assert (problem.prim, problem.attribute) == (PLATE, "primvars:skintouch:blend")
    assert message in problem.message and "at time 3, and 1 more of 5 samples" in problem.message
    assert problem.source == validate.BLEND_VALIDATOR
    only_frame_5 = UsdValidation.ValidationTimeRange(Gf.Interval(5.0, 5.0), False)
    assert validate.validate_stage(stage, only_frame_5, standard=False) == []


def test_the_simulated_blend_is_on_the_simplex(builder: StageBuilder, tmp_path: Path) -> None:
    """skintouch's own colour output passes its validator (and a corrupted one does not)."""
    import skintouch

    shot = touch_shot(builder, _color(tmp_path))
    output, root = tmp_path / "touch.usda", tmp_path / "root.usda"
    summary = skintouch.simulate(shot, output, root=root)
    assert summary.meshes[0].frames_colored > 0

    composed = Usd.Stage.Open(str(root))
    assert (
        composed.GetPrimAtPath(PLATE).GetAttribute("primvars:skintouch:blend").GetNumTimeSamples()
    )
    assert validate.validate_stage(composed, standard=False) == []

    layer = Sdf.Layer.FindOrOpen(str(output))
    path = Sdf.Path(PLATE).AppendProperty("primvars:skintouch:blend")
    t = layer.ListTimeSamplesForPath(path)[-1]
    weights = np.asarray(layer.QueryTimeSample(path, t), np.float32) * 2.0
    layer.SetTimeSample(path, t, _blend(weights))
    composed = Usd.Stage.Open(str(root))
    assert [p.attribute for p in validate.validate_stage(composed, standard=False)] == [
        "primvars:skintouch:blend"
    ]
