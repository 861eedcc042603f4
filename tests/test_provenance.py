"""Provenance: the commit every figure names, marked when the code differs from it."""

import subprocess

from mjxher.host.provenance import ROOT, commit


def test_commit_is_marked_dirty_when_tracked_files_differ_from_head(tmp_path, monkeypatch):
    monkeypatch.delenv("MJXHER_COMMIT", raising=False)

    def git(*args):
        subprocess.run(["git", *args], cwd=tmp_path, check=True, capture_output=True)

    git("init", "-q")
    (tmp_path / "a.txt").write_text("one\n")
    git("add", "a.txt")
    git("-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "one")
    head = commit(tmp_path)
    assert len(head) >= 7 and "dirty" not in head
    (tmp_path / "new.txt").write_text("untracked files do not count\n")
    assert commit(tmp_path) == head
    (tmp_path / "a.txt").write_text("two\n")
    assert commit(tmp_path) == f"{head}-dirty"
    monkeypatch.setenv("MJXHER_COMMIT", "abc1234")
    assert commit(tmp_path) == "abc1234"


def test_the_root_that_provenance_reads_is_the_repository():
    assert (ROOT / "pyproject.toml").is_file() and (ROOT / "mjxher" / "host").is_dir(), ROOT
