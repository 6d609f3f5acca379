"""A study's results directory on its own: what ``open`` accepts and refuses, the
manifest on a fresh run and on resumption, atomic part files and their names,
finished trials, the sorted table, duplicates and damaged parts, and the lock."""

import json

import pytest

pytest.importorskip("pyarrow", reason="studies need the extra [study]")

from routeplan.analysis.study.spec import loads_study  # noqa: E402
from routeplan.analysis.study.storage import COLUMNS, MANIFEST, ResultsDir, read_results  # noqa: E402
from routeplan.errors import ScenarioError  # noqa: E402
from routeplan.version import __version__  # noqa: E402

STUDY = "name: s\ntrials: 4\nseed: 7\nmethods: [{name: straight}, {name: grid}]\ngenerator: {threats: 3}\n"


def _spec(text=STUDY):
    return loads_study(text, "s.yaml")


def _row(trial, method, objective=1.0):
    return {"trial": trial, "method": method, "status": "ok", "objective": objective, "n_threats": 3}


def test_a_fresh_directory_gets_a_manifest(tmp_path):
    rd = ResultsDir(tmp_path / "out")
    m = rd.open(_spec(), resume=False)
    on_disk = json.loads((tmp_path / "out" / MANIFEST).read_text())
    assert on_disk == m
    assert m["study"] == "s" and m["seed"] == 7 and m["trials"] == 4 and m["methods"] == ["straight", "grid"]
    assert m["config_hash"] == _spec().config_hash() and m["resumed"] == [] and m["routeplan_version"] == __version__
    assert (tmp_path / "out" / "results").is_dir()
    assert rd.manifest() == m
    assert not list((tmp_path / "out").glob(".*.tmp"))


def test_open_refuses_what_it_must(tmp_path):
    rd = ResultsDir(tmp_path / "out")
    rd.open(_spec(), resume=False)
    with pytest.raises(ScenarioError, match="already holds study results; pass --resume"):
        rd.open(_spec(), resume=False)
    other = _spec(STUDY.replace("seed: 7", "seed: 8"))
    with pytest.raises(ScenarioError, match="holds another study"):
        rd.open(other, resume=True)
    junk = tmp_path / "junk"
    junk.mkdir()
    (junk / "notes.txt").write_text("x")
    with pytest.raises(ScenarioError, match="not empty and holds no study manifest"):
        ResultsDir(junk).open(_spec(), resume=True)
    locked_only = tmp_path / "lockonly"
    locked_only.mkdir()
    (locked_only / ".lock").write_text("")
    assert ResultsDir(locked_only).open(_spec(), resume=False)["resumed"] == []  # a lock file alone is empty


def test_resume_extends_trials_and_records_when(tmp_path):
    rd = ResultsDir(tmp_path / "out")
    first = rd.open(_spec(), resume=False)
    more = _spec(STUDY.replace("trials: 4", "trials: 9").replace("name: s\n", "name: renamed\n"))
    m = rd.open(more, resume=True)
    assert m["trials"] == 9 and len(m["resumed"]) == 1 and m["started"] == first["started"]
    fewer = _spec(STUDY.replace("trials: 4", "trials: 2"))
    assert rd.open(fewer, resume=True)["trials"] == 9  # never shrinks
    assert len(rd.manifest()["resumed"]) == 2


def test_parts_are_written_atomically_and_named_by_their_trials(tmp_path):
    rd = ResultsDir(tmp_path / "out")
    rd.open(_spec(), resume=False)
    path = rd.write_part([_row(3, "grid"), _row(2, "straight"), _row(2, "grid"), _row(3, "straight")])
    assert path.name == "part-0000002-0000003.parquet"
    assert rd.part_files() == [path] and rd.finished_trials() == {2, 3}
    leftover = rd.parts / ".part-0000000-0000001.parquet.tmp"
    leftover.write_bytes(b"half a part")
    rd.open(_spec(), resume=True)
    assert not leftover.exists()  # a part being written when a run was killed is dropped
    rd.write_part([_row(0, "grid", 5.0), _row(0, "straight", 4.0)])
    df = read_results(tmp_path / "out")
    assert list(df.columns) == list(COLUMNS)
    assert list(zip(df["trial"], df["method"])) == [(0, "straight"), (0, "grid"), (2, "straight"), (2, "grid"),
                                                     (3, "straight"), (3, "grid")]  # by trial, then study order
    assert df.loc[0, "objective"] == 4.0 and df["message"].isna().all()


def test_an_empty_or_missing_study_reads_clearly(tmp_path):
    rd = ResultsDir(tmp_path / "out")
    rd.open(_spec(), resume=False)
    df = read_results(tmp_path / "out")
    assert len(df) == 0 and list(df.columns) == list(COLUMNS)
    with pytest.raises(ScenarioError, match=f"no study results here \\({MANIFEST} is missing\\)"):
        read_results(tmp_path / "nothing")
    assert ResultsDir(tmp_path / "nothing").manifest() is None


def test_duplicated_and_damaged_parts_are_named(tmp_path):
    rd = ResultsDir(tmp_path / "out")
    rd.open(_spec(), resume=False)
    rd.write_part([_row(1, "grid"), _row(2, "straight")])
    (rd.parts / "part-0000001-0000002.parquet").rename(rd.parts / "part-0000001-0000002b.parquet")
    rd.write_part([_row(1, "grid"), _row(2, "straight")])
    with pytest.raises(ScenarioError, match=r"4 rows repeat a \(trial, method\) pair, e.g. trial 1 of 'grid'"):
        read_results(tmp_path / "out")  # the first repeated row in the parts' order
    (rd.parts / "part-0000009-0000009.parquet").write_bytes(b"PAR1 truncated")
    with pytest.raises(ScenarioError, match="part-0000009-0000009.parquet is damaged") as info:
        rd.part_files()
    assert "--resume runs its trials again" in str(info.value)
    with pytest.raises(ScenarioError, match="is damaged"):
        rd.open(_spec(), resume=True)  # reported before anything is written


def test_the_lock_is_exclusive_and_released(tmp_path):
    with ResultsDir(tmp_path / "new" / "deep").locked():  # creates the directory it locks
        assert (tmp_path / "new" / "deep" / ".lock").exists()
    rd = ResultsDir(tmp_path / "out")
    with rd.locked():
        holder = (tmp_path / "out" / ".lock").read_text()
        assert holder.startswith("pid ")
        with pytest.raises(ScenarioError, match="another study run \\(pid .*\\) is writing this directory"):
            with ResultsDir(tmp_path / "out").locked():
                pass
    with ResultsDir(tmp_path / "out").locked() as again:  # released on exit
        assert again.path == tmp_path / "out"


def test_a_legacy_manifest_is_read_and_renamed_on_resume(tmp_path):
    rd = ResultsDir(tmp_path / "out")
    m = rd.open(_spec(), resume=False)
    (tmp_path / "out" / MANIFEST).rename(tmp_path / "out" / "manifest.json")
    assert rd.manifest() == m
    rd.open(_spec(), resume=True)
    assert (tmp_path / "out" / MANIFEST).exists() and not (tmp_path / "out" / "manifest.json").exists()
