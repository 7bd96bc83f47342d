"""A study directory holds its own copy of the study: the study file, every training config it
names (merged over the files it extends, so that the copy stands alone) and the paper's numbers,
so that the directory alone (a shared file system on a cluster, or a copy on another machine) is
enough to continue it, test it or redraw its report.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from learner.atomic import write_text_atomically
from learner.config import ConfigError, parse_yaml, read_config
from tether.study.spec import Study, StudyError, load_study, parse_study

STUDY_FILE = "study.yaml"
CONFIGS_DIR = "configs"
PAPER_FILE = "paper.yaml"


def prepare(out: Path, study_path: Path) -> Study:
    """Copy the study into ``out``, or check that ``out`` already holds this same study."""
    files = study_files(study_path)
    changed = differing(out, files)
    if changed:
        raise another_study(out, changed[0], "continue it with the same study file, "
                            "--retrain the cells a new recipe changes, or choose another --out")
    return write_study(out, files, study_path)


def study_files(study_path: Path) -> dict[str, str]:
    """What a study directory holds of the study in ``study_path``, by file name: each training
    config flattened, the paper's numbers, and the study file naming those copies (last)."""
    _, data = load_study(study_path)
    files: dict[str, str] = {}
    training = {}
    for method, plan in data.get("training", {}).items():
        source = Path(plan["config"])
        files[f"{CONFIGS_DIR}/{method}.yaml"] = _flat_config(source, f"training.{method}.config")
        training[method] = {**plan, "config": f"{CONFIGS_DIR}/{method}.yaml",
                            "label": plan.get("label") or source.stem}
    resolved: dict[str, Any] = {**data, "training": training}
    if data.get("paper"):
        files[PAPER_FILE] = _read(Path(data["paper"]), "paper")
        resolved["paper"] = PAPER_FILE
    files[STUDY_FILE] = yaml.safe_dump(resolved, sort_keys=False)
    return files


def study_of(files: dict[str, str], source: str) -> Study:
    """The study that ``files`` (`study_files`, or a directory's `kept_files`) hold."""
    return parse_study(parse_yaml(files[STUDY_FILE]), source)


def write_study(out: Path, files: dict[str, str], study_path: Path) -> Study:
    """Write ``files`` into ``out``, each atomically and the study file last."""
    for name, text in files.items():
        (out / name).parent.mkdir(parents=True, exist_ok=True)
        write_text_atomically(out / name, text)
    return study_of(files, str(study_path))


def kept_files(out: Path) -> dict[str, str]:
    """The study and training configs ``out`` holds, by file name as `study_files` names them."""
    data = parse_yaml((out / STUDY_FILE).read_text())
    names = [STUDY_FILE, *(plan["config"] for plan in data.get("training", {}).values())]
    return {name: (out / name).read_text() for name in names}


def load_resolved(out: Path) -> Study:
    """The study a directory holds (as `prepare` left it)."""
    if not (out / STUDY_FILE).is_file():
        raise StudyError(f"{out}: no {STUDY_FILE} there, so no study to continue or report")
    study, _ = load_study(out / STUDY_FILE)
    return study


def paper_numbers(out: Path, study: Study) -> dict[str, Any]:
    """The paper's numbers the study directory keeps; empty without a paper file."""
    if not study.paper:
        return {}
    return yaml.safe_load((out / study.paper).read_text()) or {}


def _flat_config(path: Path, key: str) -> str:
    """The training config as one file: its ``extends`` chain merged in, comments dropped."""
    try:
        return yaml.safe_dump(read_config(path), sort_keys=False)
    except ConfigError as err:
        raise StudyError(f"{key}: {err}") from None


def _read(path: Path, key: str) -> str:
    try:
        return path.read_text()
    except OSError as err:
        raise StudyError(f"{key}: cannot read {path}: {err.strerror}") from None


def differing(out: Path, files: dict[str, str]) -> list[str]:
    """The files ``out`` holds that differ from ``files``. A directory keeps one study:
    continuing it with a changed file would mix two. The paper's numbers and text, and the
    held-out stream the models are also played on, are not part of the experiment (nothing
    trains or tests by them), so a newer copy replaces them."""
    return [name for name, text in files.items() if name != PAPER_FILE and (out / name).is_file()
            and _experiment(name, (out / name).read_text()) != _experiment(name, text)]


def _experiment(name: str, text: str) -> Any:
    """What of a kept file makes the experiment: all of it, but the study file's ``holdout``."""
    data = parse_yaml(text)
    return {k: v for k, v in data.items() if k != "holdout"} if name == STUDY_FILE else data


def another_study(out: Path, name: str, advice: str, how: str = "") -> StudyError:
    """The refusal of a study file that ``out``'s copy does not hold, ``how`` it differs."""
    return StudyError(f"{out} holds a study whose {name} differs from this one's{how}: {advice}")
