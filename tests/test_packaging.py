"""The distribution: one top-level package, conf/ inside the wheel, works from any folder."""

import subprocess
import sys
import zipfile


def test_wheel_has_one_top_level_package_and_ships_conf(tmp_path):
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--no-deps",
            "--no-build-isolation",
            "-q",
            "-w",
            str(tmp_path),
            str(root),
        ],
        check=True,
        capture_output=True,
        timeout=300,
    )
    (wheel,) = tmp_path.glob("parce_bench-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    top = {n.split("/")[0] for n in names if not n.split("/")[0].endswith(".dist-info")}
    assert top == {"parce_bench"}, top
    for required in (
        "parce_bench/conf/config.yaml",
        "parce_bench/conf/profile/quick.yaml",
        "parce_bench/sim/__init__.py",
        "parce_bench/estimators/__init__.py",
        "parce_bench/planners/__init__.py",
    ):
        assert required in names, required
    entry_points = (
        zipfile.ZipFile(wheel)
        .read(next(n for n in names if n.endswith("entry_points.txt")))
        .decode()
    )
    assert "[parce_bench.estimators]" in entry_points


def test_no_top_level_sim_module_outside_the_repo(tmp_path):
    code = (
        "import importlib.util as u; "
        "print([m for m in ('sim', 'planners', 'estimators') if u.find_spec(m)])"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, check=True
    ).stdout.strip()
    assert out == "[]"
