"""`microassist export --format lerobot` read by pyarrow with the columns, dtypes, shapes, names
and units meta/info.json declares (float32 as LeRobot loads them; the exact float64 samples in
meta/microassist/samples.parquet), and `microassist import` giving back the same files. LeRobot
and lerobot-doctor themselves: test_lerobot_tools.py (the tools venv)."""

import json
import subprocess

import numpy as np
import pyarrow.parquet as pq
import pytest

ARROW_DTYPE = {"float64": "double", "float32": "float", "int64": "int64", "string": "string"}


@pytest.fixture(scope="module")
def demos(cli, tmp_path_factory):
    d = tmp_path_factory.mktemp("demos")
    subprocess.run([cli, "demo", "--out", str(d), "--tasks", "2", "--seed", "3"], check=True, capture_output=True)
    return d


@pytest.fixture(scope="module")
def dataset(cli, demos, tmp_path_factory):
    ds = tmp_path_factory.mktemp("lerobot") / "ds"
    subprocess.run(
        [cli, "export", "--format", "lerobot", "--demos", str(demos), "--out", str(ds)],
        check=True, capture_output=True,
    )
    return ds


def test_parquet_columns_match_info_json(dataset, demos):
    info = json.loads((dataset / "meta" / "info.json").read_text())
    assert info["codebase_version"] == "v3.0" and info["fps"] == 25
    table = pq.read_table(dataset / "data" / "chunk-000" / "file-000.parquet")
    assert set(table.column_names) == set(info["features"])
    for name, f in info["features"].items():
        col = table.schema.field(name).type
        if f["shape"] == [1]:
            assert str(col) == ARROW_DTYPE[f["dtype"]], name
        else:
            assert col.list_size == f["shape"][0] and str(col.value_type) == ARROW_DTYPE[f["dtype"]], name
            assert len(f["names"]) == len(f["units"]) == f["shape"][0]
    assert info["features"]["observation.state"]["units"] == ["um"] * 6
    assert info["total_frames"] == table.num_rows
    # the state is the demo CSV's columns, row for row
    csvs = sorted(demos.glob("*.csv"))
    first = np.genfromtxt(csvs[0], delimiter=",", names=True, dtype=None, encoding="utf-8")
    state = np.array(table.column("observation.state").to_pylist())
    ep = np.array(table.column("episode_index"))
    cols = info["features"]["observation.state"]["names"]
    expect = np.column_stack([first[c] for c in cols])
    np.testing.assert_array_equal(state[ep == 0], expect.astype(np.float32))
    # the exact samples keep every CSV column, the holding pipette's included
    exact = pq.read_table(dataset / "meta" / "microassist" / "samples.parquet")
    eep = np.array(exact.column("episode_index"))
    for c in ("t_s", *cols, "holding_x_um", "holding_y_um", "holding_z_um", "polar_body_angle_rad"):
        np.testing.assert_array_equal(np.array(exact.column(c))[eep == 0], first[c], err_msg=c)
    # timestamps are frame_index / fps (LeRobot's sync check)
    ts = np.array(table.column("timestamp"))
    fi = np.array(table.column("frame_index"))
    np.testing.assert_allclose(ts, fi / 25.0, atol=1e-4)
    episodes = pq.read_table(dataset / "meta" / "episodes" / "chunk-000" / "file-000.parquet")
    assert episodes.num_rows == info["total_episodes"] == len(csvs)
    assert sum(episodes.column("length").to_pylist()) == table.num_rows
    tasks = pq.read_table(dataset / "meta" / "tasks.parquet")
    assert tasks.column("task_index").to_pylist() == [0]
    stats = json.loads((dataset / "meta" / "stats.json").read_text())
    np.testing.assert_allclose(stats["observation.state"]["mean"], state.mean(axis=0))


def test_import_gives_back_the_same_demo_files(cli, dataset, demos, tmp_path):
    back = tmp_path / "back"
    subprocess.run(
        [cli, "import", "--format", "lerobot", "--dataset", str(dataset), "--out", str(back)],
        check=True, capture_output=True,
    )
    names = sorted(p.name for p in demos.iterdir())
    assert sorted(p.name for p in back.iterdir()) == names
    for n in names:
        assert (back / n).read_bytes() == (demos / n).read_bytes(), n


def test_export_refuses_to_overwrite(cli, demos, dataset):
    r = subprocess.run(
        [cli, "export", "--format", "lerobot", "--demos", str(demos), "--out", str(dataset)],
        capture_output=True, text=True,
    )
    assert r.returncode != 0 and "not empty" in r.stderr
