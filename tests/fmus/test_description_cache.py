"""The model-description cache inside FmuArchive (orchestrator/fmu_archive.py DescriptionCache).

FmuArchive is the loader the gateway uses, so the cache is attacked like the rest of it: the
same bytes are parsed once, any changed byte (even at the same path) is a new parse, a refused
archive is never stored and is refused again, a cached description never lets an archive skip
the checks that follow the parse, and no caller can change what the next open sees.
"""

from __future__ import annotations

import hashlib
import pickle
import shutil
import threading
from pathlib import Path

import pytest

from orchestrator import fmu_archive
from orchestrator.fmu_archive import DESCRIPTIONS, DescriptionCache, FmuArchive, FmuError
from tests.fmus import hostile


@pytest.fixture
def out(tmp_path: Path) -> Path:
    d = tmp_path / "hostile"
    d.mkdir()
    return d


@pytest.fixture
def controller(fmu_dir: Path, tmp_path: Path) -> Path:
    """A private copy of the controller FMU (tests overwrite it in place)."""
    path = tmp_path / "MtapsController.fmu"
    shutil.copyfile(fmu_dir / "MtapsController.fmu", path)
    return path


def digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def variables(md) -> list[tuple]:
    return [(v.name, v.causality, v.variability, v.start) for v in md.modelVariables]


def test_same_bytes_are_parsed_once_and_each_open_gets_its_own_copy(controller):
    DESCRIPTIONS.clear()
    before = DESCRIPTIONS.parses
    with FmuArchive.open(controller, name="a") as a, FmuArchive.open(controller, name="b") as b:
        assert DESCRIPTIONS.parses == before + 1
        assert a.sha256 in DESCRIPTIONS
        assert a.model_description is not b.model_description
        assert a.model_description.modelVariables is not b.model_description.modelVariables
        assert a.model_description.guid == b.model_description.guid
        assert variables(a.model_description) == variables(b.model_description)
        assert len(a.model_description.modelVariables) > 10


def test_a_caller_editing_its_description_cannot_change_the_next_open(controller):
    with FmuArchive.open(controller, name="a") as a:
        guid = a.model_description.guid
        names = variables(a.model_description)
        a.model_description.guid = "{tampered}"
        a.model_description.modelVariables[0].start = "1e9"
        a.model_description.modelVariables.clear()
        a.model_description.coSimulation.modelIdentifier = "../../evil"
    with FmuArchive.open(controller, name="b") as b:
        assert b.model_description.guid == guid
        assert variables(b.model_description) == names
        assert b.model_identifier == "MtapsController"


def test_changed_bytes_at_the_same_path_are_a_new_parse(controller, out):
    with FmuArchive.open(controller, name="a") as a:
        guid = a.model_description.guid
        first = a.sha256
    other = "{11111111-2222-3333-4444-555555555555}"
    shutil.copyfile(hostile.guid_mismatch(controller, out, guid=other), controller)
    before = DESCRIPTIONS.parses
    with FmuArchive.open(controller, name="b") as b:
        assert b.sha256 != first
        assert DESCRIPTIONS.parses == before + 1
        assert b.model_description.guid == other != guid


def test_a_refused_description_is_never_stored_and_is_refused_every_time(controller, out):
    bad = hostile.entity_model_description(controller, out)
    before = DESCRIPTIONS.parses
    for _ in range(2):
        with pytest.raises(FmuError, match="DTD or entity"):
            FmuArchive.open(bad, name="controller")
    assert digest(bad) not in DESCRIPTIONS
    assert DESCRIPTIONS.parses == before
    # once the good bytes at a path are cached, hostile bytes written to that path are refused
    with FmuArchive.open(controller, name="a"):
        pass
    shutil.copyfile(bad, controller)
    with pytest.raises(FmuError, match="DTD or entity"):
        FmuArchive.open(controller, name="controller")


def test_a_cached_description_does_not_skip_the_checks_after_the_parse(controller, out):
    """The zip, the binary and the source-file paths are vetted on every open: an archive
    whose modelDescription.xml is the cached one's (or one edit away) is refused for a
    missing library, an escaping source file or a symlink member."""
    with FmuArchive.open(controller, name="a"):
        pass
    with pytest.raises(FmuError, match="no binary for this platform"):
        FmuArchive.open(hostile.missing_binary(controller, out), name="controller")
    with pytest.raises(FmuError, match="source file"):
        FmuArchive.open(hostile.escaping_source_file(controller, out), name="controller")
    with pytest.raises(FmuError, match="symlink"):
        FmuArchive.open(hostile.symlink_member(controller, out), name="controller")


def test_reopen_keeps_its_description_separate_from_later_opens(controller):
    with FmuArchive.open(controller, name="a") as a:
        again = a.reopen()
        try:
            assert again.model_description.guid == a.model_description.guid
        finally:
            again.close()
        a.model_description.guid = "{tampered}"
    with FmuArchive.open(controller, name="b") as b:
        assert b.model_description.guid != "{tampered}"


def test_the_cache_keeps_at_most_max_entries_least_recently_used_first(fmu_dir):
    cache = DescriptionCache(max_entries=2)
    datas = {
        m: (fmu_dir / f"{m}.fmu").read_bytes()
        for m in ("MtapsController", "ShipMotion", "MtapsPositioner")
    }
    shas = {m: hashlib.sha256(d).hexdigest() for m, d in datas.items()}

    def get(m: str):
        return cache.get(datas[m], lambda cause: f"{m}: {cause}")

    assert get("MtapsController").modelName == "MtapsController"
    assert get("ShipMotion").modelName == "ShipMotion"
    get("MtapsController")  # used again: ShipMotion is now the oldest
    assert cache.parses == 2
    assert get("MtapsPositioner").modelName == "MtapsPositioner"
    assert len(cache) == 2
    assert shas["ShipMotion"] not in cache
    assert shas["MtapsController"] in cache
    get("ShipMotion")
    assert cache.parses == 4
    cache.clear()
    assert len(cache) == 0


def test_threads_opening_the_same_fmu_all_get_the_right_description(controller):
    DESCRIPTIONS.clear()
    with FmuArchive.open(controller, name="ref") as ref:
        expected = variables(ref.model_description)
    DESCRIPTIONS.clear()
    got: list[list[tuple]] = []
    errors: list[BaseException] = []

    def worker() -> None:
        try:
            for _ in range(5):
                with FmuArchive.open(controller, name="t") as arc:
                    got.append(variables(arc.model_description))
        except BaseException as exc:  # reported below
            errors.append(exc)

    threads = [threading.Thread(target=worker) for _ in range(6)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors
    assert len(got) == 30
    assert all(g == expected for g in got)
    assert len(DESCRIPTIONS) == 1


def test_a_description_pickle_cannot_copy_is_used_uncached(controller, monkeypatch):
    """Fault injection: pickle refusing the description leaves the open working (the parse
    is used as it is) and stores nothing, so every open parses again."""

    def refuse(*args, **kwargs):
        raise pickle.PicklingError("cannot pickle this description")

    DESCRIPTIONS.clear()
    monkeypatch.setattr(fmu_archive.pickle, "dumps", refuse)
    before = DESCRIPTIONS.parses
    for _ in range(2):
        with FmuArchive.open(controller, name="a") as arc:
            assert arc.model_identifier == "MtapsController"
            assert len(arc.model_description.modelVariables) > 10
    assert len(DESCRIPTIONS) == 0
    assert DESCRIPTIONS.parses == before + 2
