"""`tether study --retrain`: a new recipe for some cells retires them (moved, never deleted) and
keeps every other finished cell, on a study directory written by hand (no processes run)."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from tests.conftest import ROOT
from tether.study import engine
from tether.study.command import study_command
from tether.study.results import (
    cell_dir,
    gather,
    model_path,
    read_events,
    read_json,
    restore,
    write_json,
    write_results,
)
from tether.study.retrain import RETIRED_DIR, prepare_retraining, retire
from tether.study.spec import StudyError, cells
from tether.study.store import STUDY_FILE, load_resolved, prepare

FAILING = ["dqn-4r-fail50-s0", "dqn-4r-fail50-s1"]
KEPT = ["dqn-4r-open-s0", "dqn-4r-open-s1"]
PROGRESS = {"algorithm.progress_reward_per_m": 20}
"""The new recipe: the progress reward, for the cells trained with failures."""


def study_data(**changes) -> dict:
    data = {"name": "by-hand", "methods": ["dqn"], "seeds": [0, 1],
            "training": {"dqn": {"config": str(ROOT / "configs/dqn-fast.yaml"),
                                 "set": {"episodes.count": 300}}},
            "conditions": {"open": {}, "fail50": {"failures": 0.5}},
            "test_episodes": 500,
            "experiments": {"resilience": {"train": ["4r-open", "4r-fail50"], "test": [{}]}}}
    return data | changes


def write_study_file(path: Path, data: dict) -> Path:
    path.write_text(yaml.safe_dump(data))
    return path


def trained_by_hand(out: Path, names: list[str], successes: int) -> None:
    """Unit files of ``names`` trained and tested at every point, as the study's units write them."""
    for cell in cells(load_resolved(out)):
        if cell.name not in names:
            continue
        model_path(out, cell).parent.mkdir(parents=True, exist_ok=True)
        model_path(out, cell).write_bytes(f"model {successes}".encode())
        write_json(cell_dir(out, cell) / "trained.json", {
            "episodes": 300, "env_ticks": 1000, "wall_s": 60.0, "selected_checkpoint": "episode-00100.pt",
            "validation": {"episodes": 20, "successes": 20, "success_rate": 1.0}, "provenance": None})
        for point, _, _ in cell.points:
            write_json(cell_dir(out, cell) / "tests" / f"{point.name}.json", {
                "episodes": 500, "successes": successes, "success_rate": successes / 500,
                "mean_ticks": 2000.0, "wall_s": 10.0})


def gathered(out: Path) -> dict:
    study = load_resolved(out)
    results = gather(out, study, cells(study))
    write_results(out, results)
    return results


@pytest.fixture
def finished(tmp_path) -> Path:
    """A study directory whose four cells are trained and tested, its results.json gathered."""
    out = tmp_path / "out"
    prepare(out, write_study_file(tmp_path / "study.yaml", study_data()))
    trained_by_hand(out, FAILING + KEPT, 400)
    gathered(out)
    return out


@pytest.fixture
def recipe(tmp_path) -> Path:
    """The study file with the progress reward for the cells trained with failures."""
    return write_study_file(tmp_path / "recipe.yaml", study_data(
        conditions={"open": {}, "fail50": {"failures": 0.5, "set": PROGRESS}}))


class Stopped(Exception):
    """Where a real run would begin training."""


def run_until_training(monkeypatch, study_file: Path, out: Path, retrain: list[str] | None) -> None:
    """`tether study FILE --out OUT --retrain ...` up to the point it would start training."""
    monkeypatch.setattr(engine, "restore", lambda *args: (_ for _ in ()).throw(Stopped()))
    with pytest.raises(Stopped):
        study_command(study_file, out, only=None, dry_run=False, address=None, report=None,
                      retrain=retrain)


def snapshot(out: Path) -> dict[str, bytes]:
    """Every file the study directory holds, by path."""
    return {str(p.relative_to(out)): p.read_bytes() for p in sorted(out.rglob("*")) if p.is_file()}


def test_a_changed_recipe_is_refused_without_retrain(finished, recipe):
    before = snapshot(finished)
    with pytest.raises(StudyError, match="differs from this one's.*--retrain"):
        study_command(recipe, finished, only=None, dry_run=False, address=None, report=None,
                      retrain=None)
    assert snapshot(finished) == before


def test_a_changed_cell_that_no_pattern_matches_is_refused_naming_it(finished, recipe):
    before = snapshot(finished)
    with pytest.raises(StudyError, match=r"^1 cells train differently .* dqn-4r-fail50-s1$"):
        prepare_retraining(finished, recipe, ["dqn-4r-fail50-s0"])
    assert snapshot(finished) == before


def test_a_retrain_pattern_that_matches_no_cell_is_refused(finished, recipe):
    with pytest.raises(StudyError, match=r"--retrain ddqn-\*: no cell matches"):
        prepare_retraining(finished, recipe, ["dqn-4r-fail50-*", "ddqn-*"])
    assert not (finished / RETIRED_DIR).exists()


def test_a_change_beyond_what_cells_train_with_is_refused_even_with_retrain(finished, tmp_path):
    changed = write_study_file(tmp_path / "more.yaml", study_data(
        test_episodes=100, conditions={"open": {}, "fail50": {"failures": 0.5, "set": PROGRESS}}))
    with pytest.raises(StudyError, match=f"{STUDY_FILE} differs from this one's in test_episodes, not only"):
        prepare_retraining(finished, changed, ["*"])
    assert not (finished / RETIRED_DIR).exists()


def test_retrain_retires_the_matched_cells_and_keeps_every_other(monkeypatch, finished, recipe):
    before = snapshot(finished)
    run_until_training(monkeypatch, recipe, finished, ["dqn-4r-fail50-*"])
    retired = sorted((finished / RETIRED_DIR).iterdir())
    assert [folder.name.rsplit("-", 1)[0] for folder in retired] == FAILING
    for name, folder in zip(FAILING, retired, strict=True):
        assert (folder / "models" / f"{name}.pt").read_bytes() == before[f"models/{name}.pt"]
        assert (folder / "cells" / name / "trained.json").read_bytes() == before[f"cells/{name}/trained.json"]
        assert read_json(folder / "results.json")["cell"]["status"] == "trained"
        assert not model_path(finished, name).exists() and not cell_dir(finished, name).exists()
    after = snapshot(finished)
    kept = {path: data for path, data in before.items() if any(f"/{name}" in path for name in KEPT)}
    assert kept and all(after[path] == data for path, data in kept.items())
    assert load_resolved(finished).conditions["fail50"].set == PROGRESS  # the copy is the new file
    assert [e["cell"] for e in read_events(finished) if e["event"] == "retired"] == FAILING
    assert not {row["cell"] for row in read_json(finished / "results.json")["rows"]} & set(FAILING)
    study = load_resolved(finished)
    assert restore(finished, study, cells(study)) == 0  # nothing of the retired cells comes back
    results = gathered(finished)
    assert {name: entry["status"] for name, entry in results["cells"].items()} == (
        dict.fromkeys(FAILING, "not run yet") | dict.fromkeys(KEPT, "trained"))
    assert sorted(row["cell"] for row in results["rows"]) == KEPT
    assert {name: results["cells"][name]["run_config"]["algorithm"]["progress_reward_per_m"]
            for name in FAILING + KEPT} == dict.fromkeys(FAILING, 20) | dict.fromkeys(KEPT, 0.0)


def test_the_same_retrain_again_retires_nothing_more(monkeypatch, finished, recipe):
    run_until_training(monkeypatch, recipe, finished, ["dqn-4r-fail50-*"])
    trained_by_hand(finished, FAILING, 480)  # trained again under the new recipe
    gathered(finished)
    before = snapshot(finished)
    run_until_training(monkeypatch, recipe, finished, ["dqn-4r-fail50-*"])
    assert snapshot(finished) == before
    assert len(list((finished / RETIRED_DIR).iterdir())) == 2


def test_a_retrain_stopped_before_the_new_copy_is_written_continues(monkeypatch, finished, recipe):
    study = load_resolved(finished)
    first = next(cell for cell in cells(study) if cell.name == FAILING[0])
    retire(finished, first, read_json(finished / "results.json"))  # then the command was killed
    run_until_training(monkeypatch, recipe, finished, ["dqn-4r-fail50-*"])
    assert sorted(folder.name.rsplit("-", 1)[0] for folder in (finished / RETIRED_DIR).iterdir()) == FAILING
    assert load_resolved(finished).conditions["fail50"].set == PROGRESS


def test_a_dry_run_says_what_it_would_retire_and_retires_nothing(finished, recipe, capsys):
    before = snapshot(finished)
    study_command(recipe, finished, only=None, dry_run=True, address=None, report=None,
                  retrain=["dqn-4r-fail50-*"])
    said = capsys.readouterr().out.splitlines()[0]
    assert said.startswith("--retrain: would retire 2 cells") and said.endswith(", ".join(FAILING))
    assert snapshot(finished) == before


def test_a_methods_overlay_for_one_condition_retrains_only_that_methods_cells(tmp_path):
    two = {"dqn": {"config": str(ROOT / "configs/dqn-fast.yaml")},
           "ddqn": {"config": str(ROOT / "configs/ddqn-fast.yaml")}}
    out = tmp_path / "out"
    prepare(out, write_study_file(tmp_path / "two.yaml", study_data(methods=["dqn", "ddqn"],
                                                                       training=two)))
    everyone = [cell.name for cell in cells(load_resolved(out))]
    trained_by_hand(out, everyone, 400)
    gathered(out)
    overlay = {**two, "dqn": {**two["dqn"], "conditions": {"fail50": PROGRESS}}}
    recipe = write_study_file(tmp_path / "overlay.yaml", study_data(methods=["dqn", "ddqn"],
                                                                     training=overlay))
    prepare_retraining(out, recipe, ["dqn-4r-fail50-*"])  # no other cell trains differently
    assert sorted(folder.name.rsplit("-", 1)[0] for folder in (out / RETIRED_DIR).iterdir()) == FAILING
    results = gathered(out)
    assert {name: results["cells"][name]["run_config"]["algorithm"]["progress_reward_per_m"]
            for name in everyone} == dict.fromkeys(everyone, 0.0) | dict.fromkeys(FAILING, 20)


@pytest.mark.parametrize(("overlay", "message"), [
    ({"conditions": {"fail75": PROGRESS}},
     r"training\.dqn\.conditions: 'fail75' is not under conditions \(allowed: fail50, open\)"),
    ({"kinds": {"8r-open": PROGRESS}},
     r"training\.dqn\.kinds: '8r-open' is not a kind any experiment trains "
     r"\(allowed: 4r-fail50, 4r-open\)"),
])
def test_a_methods_overlay_must_name_a_condition_or_kind_of_the_study(overlay, message, tmp_path):
    unknown = {"dqn": {"config": str(ROOT / "configs/dqn-fast.yaml"), **overlay}}
    with pytest.raises(StudyError, match=message):
        prepare(tmp_path / "out", write_study_file(tmp_path / "bad.yaml",
                                                   study_data(training=unknown)))


def test_a_methods_overlay_for_one_kind_retrains_only_that_kinds_cells(tmp_path):
    """A kind's overlay comes after its condition's: a team size can take what its condition's
    other team sizes do not."""
    resilience = {"train": ["4r-open", "4r-fail50", "8r-fail50"], "test": [{}]}
    data = study_data(experiments={"resilience": resilience})
    out = tmp_path / "out"
    prepare(out, write_study_file(tmp_path / "plain.yaml", data))
    everyone = [cell.name for cell in cells(load_resolved(out))]
    trained_by_hand(out, everyone, 400)
    gathered(out)
    dqn = data["training"]["dqn"] | {"conditions": {"fail50": PROGRESS},
                                     "kinds": {"8r-fail50": {"algorithm.progress_reward_per_m": 50}}}
    recipe = write_study_file(tmp_path / "kinds.yaml", data | {"training": {"dqn": dqn}})
    with pytest.raises(StudyError, match="^2 cells train differently"):
        prepare_retraining(out, recipe, ["dqn-8r-*"])  # the 4-robot fail50 cells change too
    prepare_retraining(out, recipe, ["dqn-*-fail50-*"])
    rewards = {name: entry["run_config"]["algorithm"]["progress_reward_per_m"]
               for name, entry in gathered(out)["cells"].items()}
    assert rewards == dict.fromkeys(KEPT, 0.0) | dict.fromkeys(FAILING, 20) | {
        "dqn-8r-fail50-s0": 50, "dqn-8r-fail50-s1": 50}


def test_a_new_training_config_file_changes_every_cell_of_its_method(monkeypatch, finished, tmp_path):
    config = tmp_path / "dqn-progress.yaml"
    config.write_text(yaml.safe_dump({"extends": str(ROOT / "configs/dqn-fast.yaml"),
                                      "algorithm": {"progress_reward_per_m": 20}}))
    recipe = write_study_file(tmp_path / "recipe.yaml", study_data(
        training={"dqn": {"config": str(config), "set": {"episodes.count": 300}}}))
    with pytest.raises(StudyError, match=f"^2 cells train differently .*: {', '.join(KEPT)}$"):
        prepare_retraining(finished, recipe, ["dqn-4r-fail50-*"])
    run_until_training(monkeypatch, recipe, finished, ["dqn-*"])
    results = gathered(finished)  # the copy's config replaced under the same name, read anew
    assert {entry["status"] for entry in results["cells"].values()} == {"not run yet"}
    assert {entry["run_config"]["algorithm"]["progress_reward_per_m"]
            for entry in results["cells"].values()} == {20}
