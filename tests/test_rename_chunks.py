"""scripts/rename_chunks.py: a policy file copied under another name keeps its stored benchmark episodes."""
from __future__ import annotations

import shutil
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from khalasi_fixtures import load_script, untrained_policy_file

from khalasi_policy.chunk_store import ChunkStore
from khalasi_policy.generalisation import CASE_TABLE


def _task(controller: str) -> dict:
    return {"case": CASE_TABLE[0], "controller": controller, "first": 0, "n": 2}


def test_a_renamed_policys_chunks_are_read_back_under_its_new_name(tmp_path, capsys):
    old, new, other = tmp_path / "cand.pt", tmp_path / "ship.pt", tmp_path / "other.pt"
    untrained_policy_file(old, 0)
    untrained_policy_file(other, 1)
    shutil.copy(old, new)
    store = ChunkStore(tmp_path / "a.jsonl")
    store.put(_task(str(old)), ([{"controller": str(old), "success": True}] * 2, 1.5))
    store.put(_task("go_to_goal:0.35"), ([{"controller": "go_to_goal:0.35", "success": False}] * 2, 0.5))
    script = load_script("rename_chunks")
    assert script.main([str(tmp_path / "a.jsonl"), str(tmp_path / "b.jsonl"), f"{old}={new}"]) == 0
    assert "1 chunks" in capsys.readouterr().out
    back = ChunkStore(tmp_path / "b.jsonl")
    recs, secs = back.get(_task(str(new)))
    assert secs == 1.5 and {r["controller"] for r in recs} == {str(new)}
    assert back.get(_task(str(old))) is None                           # moved, not copied
    assert back.get(_task("go_to_goal:0.35")) is not None              # other chunks as they were
    # a file with other bytes is not the same policy: refused, nothing written
    assert script.main([str(tmp_path / "a.jsonl"), str(tmp_path / "c.jsonl"), f"{old}={other}"]) == 2
    assert "not the same policy file" in capsys.readouterr().err and not (tmp_path / "c.jsonl").exists()


def test_keep_and_episodes_write_only_what_a_report_reads_once(tmp_path):
    store = ChunkStore(tmp_path / "a.jsonl")
    for ctl in ("go_to_goal:0.35", "naive"):
        for first in (0, 2):
            store.put({**_task(ctl), "first": first}, ([{"controller": ctl}] * 2, 1.0))
    text = (tmp_path / "a.jsonl").read_text()
    (tmp_path / "a.jsonl").write_text(text + text.splitlines()[0] + "\n")      # a chunk stored twice
    script = load_script("rename_chunks")
    assert script.main([str(tmp_path / "a.jsonl"), str(tmp_path / "b.jsonl"), "--keep", "go_to_goal:0.35",
                        "--episodes", "2"]) == 0
    back = ChunkStore(tmp_path / "b.jsonl")
    assert len((tmp_path / "b.jsonl").read_text().splitlines()) == 1
    assert back.get(_task("go_to_goal:0.35")) is not None and back.get(_task("naive")) is None


def test_current_drops_the_chunks_of_a_files_earlier_version(tmp_path):
    pol = tmp_path / "ship.pt"
    untrained_policy_file(pol, 0)
    store = ChunkStore(tmp_path / "a.jsonl")
    store.put(_task(str(pol)), ([{"controller": str(pol), "v": 0}] * 2, 1.0))     # the version shipped before
    untrained_policy_file(pol, 1)                                                  # the file replaced
    store = ChunkStore(tmp_path / "a.jsonl")                  # a store hashes a file once: a new one sees the change
    store.put(_task(str(pol)), ([{"controller": str(pol), "v": 1}] * 2, 1.0))
    store.put(_task("naive"), ([{"controller": "naive"}] * 2, 1.0))
    script = load_script("rename_chunks")
    assert script.main([str(tmp_path / "a.jsonl"), str(tmp_path / "b.jsonl"), "--keep", str(pol), "naive",
                        "--current"]) == 0
    lines = (tmp_path / "b.jsonl").read_text().splitlines()
    assert len(lines) == 2                                    # the file's current chunk and the baseline's
    recs, _ = ChunkStore(tmp_path / "b.jsonl").get(_task(str(pol)))
    assert {r["v"] for r in recs} == {1}
    assert script.main([str(tmp_path / "a.jsonl"), str(tmp_path / "c.jsonl"), "--keep", str(pol), "naive"]) == 0
    assert len((tmp_path / "c.jsonl").read_text().splitlines()) == 3     # without --current both versions stay
