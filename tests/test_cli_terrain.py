"""``afmpc terrain`` and ``afmpc render``: files written, determinism, one-line errors."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import imageio.v2 as imageio
import pytest

from afmpc.cli import main
from afmpc.terrain import Terrain

RENDER_SIZE = ["--width", "160", "--height", "90"]


def terrain_file(tmp_path, name: str = "course.json", *extra: str) -> str:
    path = str(tmp_path / name)
    assert main(["terrain", "--seed", "3", "--stones", "5", "-o", path, *extra]) == 0
    return path


def one_line_error(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert err and "\n" not in err and "Traceback" not in err
    return err


def test_terrain_writes_a_loadable_course(tmp_path, capsys) -> None:
    path = terrain_file(tmp_path)
    terrain = Terrain.load(path)
    assert len(terrain.stepping_stones) == 5
    out = capsys.readouterr().out.splitlines()
    assert out[-1].startswith(f"wrote {path}")
    assert len(out) == 1 + len(terrain.stones) + 1  # header, one line per stone, summary


def test_terrain_same_seed_same_file(tmp_path) -> None:
    a, b = terrain_file(tmp_path, "a.json"), terrain_file(tmp_path, "b.json")
    with open(a, encoding="utf-8") as fa, open(b, encoding="utf-8") as fb:
        assert fa.read() == fb.read()


def test_terrain_nominal_and_options(tmp_path) -> None:
    nominal = Terrain.load(terrain_file(tmp_path, "n.json", "--nominal"))
    course = Terrain.load(terrain_file(tmp_path, "c.json"))
    assert [s.x for s in nominal.stones] == [s.x for s in course.stones]
    assert all(s.shape == "flat" and s.top == nominal.start.top for s in nominal.stepping_stones)
    flat = Terrain.load(terrain_file(tmp_path, "f.json", "--shapes", "flat", "--height", "0"))
    assert all(s.shape == "flat" and s.top == 0.0 for s in flat.stepping_stones)


def test_terrain_platform_sets_the_run_up_and_keeps_the_stones(tmp_path) -> None:
    """--platform M: the start platform is M long from the same rear edge (feet at x = 0), and the
    stones keep their distances from its front edge (the platform length draws no random number)."""
    default = Terrain.load(terrain_file(tmp_path, "d.json"))
    short = Terrain.load(terrain_file(tmp_path, "s.json", "--platform", "0.6"))
    assert short.start.size_x == pytest.approx(0.6)
    assert short.start.x_min == pytest.approx(default.start.x_min)
    shift = default.start.x_max - short.start.x_max
    assert shift == pytest.approx(1.0)
    for a, b in zip(default.stones[1:], short.stones[1:], strict=True):
        assert a.x - b.x == pytest.approx(shift) and (a.top, a.size_x, a.shape) == (b.top, b.size_x, b.shape)


@pytest.mark.parametrize("argv", [
    ["--platform", "0.3"],
    ["--stones", "0"],
    ["--stones", "51"],
    ["--seed", "-1"],
    ["--gap-min", "abc"],
    ["--shapes", "square"],
])
def test_terrain_bad_option_is_an_argparse_error(tmp_path, capsys, argv) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["terrain", "-o", str(tmp_path / "x.json"), *argv])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("afmpc terrain: error:")
    assert not (tmp_path / "x.json").exists()


def test_terrain_inconsistent_options_name_the_option(tmp_path, capsys) -> None:
    out = str(tmp_path / "x.json")
    assert main(["terrain", "-o", out, "--gap-min", "0.3", "--gap-max", "0.2"]) == 2
    assert "--gap-max" in one_line_error(capsys)
    assert main(["terrain", "-o", out, "--gap-min", "0.05"]) == 2  # closer than the largest stone
    assert "--gap-min" in one_line_error(capsys)
    assert main(["terrain", "-o", str(tmp_path / "no_dir" / "x.json")]) == 2
    assert "cannot write" in one_line_error(capsys)


@pytest.mark.parametrize("content", [None, "{not json", '{"format": "afmpc.terrain"}'])
def test_render_bad_file_is_one_line(tmp_path, capsys, content) -> None:
    path = tmp_path / "bad.json"
    if content is not None:
        path.write_text(content, encoding="utf-8")
    png = tmp_path / "scene.png"
    assert main(["render", str(path), "-o", str(png), *RENDER_SIZE]) == 2
    assert one_line_error(capsys).startswith("afmpc render: error:")
    assert not png.exists()


def test_render_writes_a_png(tmp_path, capsys) -> None:
    course = terrain_file(tmp_path)
    png = tmp_path / "scene.png"
    assert main(["render", course, "-o", str(png), "--camera", "track", *RENDER_SIZE]) == 0
    image = imageio.imread(png)
    assert image.shape[:2] == (90, 160)
    assert capsys.readouterr().out.strip().splitlines()[-1].startswith(f"wrote {png}")
