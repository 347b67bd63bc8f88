"""The model registry: ``<root>/<name>/<model-id>/`` directories, model cards, lookup, diffs and publishing.

Each model directory holds ``model.safetensors``, ``config.json`` (architecture, window spec,
normalisation statistics, ``drive``), ``training.json`` (lineage and final metrics),
``metrics.parquet`` (per epoch) and ``README.md`` (a Hugging Face model card). The same files
are the Hugging Face model-repo layout, so publishing copies or uploads them unchanged.
"""

from __future__ import annotations

import json
import shutil
from dataclasses import dataclass
from functools import cache, cached_property
from importlib.resources import files
from pathlib import Path
from typing import Any

import jsonschema
from huggingface_hub import CommitOperationAdd, EvalResult, HfApi, ModelCard, ModelCardData

from ..errors import FormatError, OscError
from ..io.atomic import atomic_dir, write_json_atomic, write_text_atomic
from .config import ID_LENGTH
from .train import CARD, CONFIG, METRICS, TRAINING, WEIGHTS

#: Files of a model directory, in the order they are listed and uploaded.
MODEL_FILES = (CARD, CONFIG, WEIGHTS, TRAINING, METRICS)
MIN_PREFIX = 4


@dataclass
class ModelEntry:
    """One model directory of the registry."""

    path: Path

    @property
    def model_id(self) -> str:
        """The model's id (in the registry also its directory name)."""
        return str(self.config.get("model_id", self.path.name))

    @property
    def name(self) -> str:
        """The model's name (in the registry also its parent directory's)."""
        return str(self.config.get("name", self.path.parent.name))

    @cached_property
    def config(self) -> dict[str, Any]:
        """``config.json``."""
        return _read(self.path / CONFIG)

    @cached_property
    def training(self) -> dict[str, Any]:
        """``training.json``."""
        return _read(self.path / TRAINING)


def _read(path: Path) -> dict[str, Any]:
    try:
        return dict(json.loads(path.read_text()))
    except FileNotFoundError:
        raise FormatError(f"{path.parent}: not a model directory (no {path.name})") from None
    except json.JSONDecodeError as exc:
        raise FormatError(f"{path}: not valid JSON ({exc})") from None


def is_model_dir(path: Path) -> bool:
    """Whether ``path`` is a finished model directory."""
    return path.is_dir() and all((path / f).is_file() for f in (CONFIG, WEIGHTS, TRAINING))


def list_models(root: str | Path = "models") -> list[ModelEntry]:
    """Every finished model under ``root``, sorted by name, then finishing time."""
    root = Path(root)
    if not root.is_dir():
        return []
    found = [ModelEntry(p) for n in root.iterdir() if n.is_dir() and not n.name.startswith(".")
             for p in n.iterdir() if not p.name.startswith(".") and is_model_dir(p)]
    return sorted(found, key=lambda e: (e.name, str(e.training.get("finished", "")), e.model_id))


def resolve(path_or_id: str | Path, root: str | Path = "models") -> ModelEntry:
    """The model at a directory path, or with an id (or unique id prefix of ≥ 4 hex digits) under ``root``."""
    p = Path(path_or_id)
    if is_model_dir(p):
        return ModelEntry(p)
    text = str(path_or_id)
    if p.exists():
        raise OscError(f"{p}: not a model directory (needs {CONFIG}, {WEIGHTS} and {TRAINING})")
    if len(text) < MIN_PREFIX or len(text) > ID_LENGTH or any(c not in "0123456789abcdef" for c in text):
        raise OscError(f"unknown model {text!r}: neither a model directory nor a model id")
    matches = [e for e in list_models(root) if e.model_id.startswith(text)]
    if not matches:
        raise OscError(f"unknown model id {text!r} under {root} (`osc models list` shows the ids)")
    if len(matches) > 1:
        raise OscError(f"model id prefix {text!r} is ambiguous: {', '.join(e.model_id for e in matches)}")
    return matches[0]


# -- model cards ----------------------------------------------------------------------------------

@cache
def card_schema() -> dict[str, Any]:
    """The JSON Schema of the model card's front matter, as shipped in ``schemas/``."""
    return dict(json.loads(files("oscdata._schemas").joinpath("model-card.schema.json").read_text()))


def card_problems(metadata: dict[str, Any]) -> list[str]:
    """One line per place where card front matter violates the schema."""
    validator = jsonschema.Draft202012Validator(card_schema())
    return [f"model card {'/'.join(str(p) for p in e.absolute_path) or '(root)'}: {e.message}"
            for e in sorted(validator.iter_errors(metadata), key=lambda e: list(e.absolute_path))]


def card_metadata(config: dict[str, Any], training: dict[str, Any]) -> ModelCardData:
    """Hugging Face front matter for a model: license, library, tags, dataset, eval results, oscdata block."""
    recipe, metrics = config["recipe"], training["final_metrics"]
    ds = training["dataset"]
    evals = [EvalResult(task_type="robotics", dataset_type=ds["name"], dataset_name=ds["name"], dataset_split="val",
                        metric_type=k, metric_name=k, metric_value=metrics[k])
             for k in ("joint_angle_nmse", "contact_accuracy", "goal_error_median_m") if metrics.get(k) is not None]
    window = recipe["window"]
    oscdata = {
        "model_id": config["model_id"],
        "name": config["name"],
        "preset": recipe["preset"],
        "robot": config["robot"],
        "latent_dim": recipe["model"]["latent_dim"],
        "seed": training["seed"],
        "dataset": {"name": ds["name"], "content_hash": ds["content_hash"]},
        "window": {"history": window["history"], "stride": window["stride"], "horizon": window["horizon"],
                   "contact_horizon": window["contact_horizon"], "control_frame": window["control_frame"]},
        "beta": recipe["train"]["beta"],
        "gamma": recipe["train"]["gamma"],
        "performance_predictor": recipe["model"]["predictor_hidden"] is not None,
        "metrics": {k: v for k, v in metrics.items() if not k.startswith("nmse.")},
        "drive": config["drive"],
        "package_version": training["package_version"],
    }
    return ModelCardData(license="apache-2.0", library_name="oscdata", pipeline_tag="robotics",
                         tags=["robotics", "beta-vae", "latent-space", "oscdata", config["robot"], recipe["preset"]],
                         datasets=[ds["name"]], model_name=f"{config['name']}-{config['model_id']}",
                         eval_results=evals or None, oscdata=oscdata)


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return "—" if v is None else str(v)


def render_model_card(config: dict[str, Any], training: dict[str, Any]) -> str:
    """The ``README.md`` model card; raises if its front matter does not match the schema."""
    data = card_metadata(config, training)
    problems = card_problems(data.to_dict())
    if problems:
        raise FormatError("refusing to write an invalid model card: " + problems[0])
    recipe, m, ds = config["recipe"], training["final_metrics"], training["dataset"]
    w, mc, tc = recipe["window"], recipe["model"], recipe["train"]
    drive = config["drive"]
    lines = [
        f"# {config['name']} · {config['model_id']}",
        "",
        f"β-VAE latent-space model of the `{config['robot']}` robot (preset `{recipe['preset']}`), trained with "
        f"oscdata {training['package_version']} on dataset `{ds['name']}` (content hash `{ds['content_hash']}`), "
        f"seed {training['seed']}.",
        "",
        "The encoder sees the history window X_k = [x_{k−r(N−1)}, …, x_k] (Eq. 1) and outputs (μ, log σ²); "
        "the decoder maps [z ⊕ a_k] to the future states X̂_k^+ (Eq. 2)"
        + ("; a performance predictor maps z to foot-contact logits (Eq. 4–5)." if mc["predictor_hidden"] else "."),
        "",
        "| | |",
        "|---|---|",
        f"| window | N = {w['history']}, r = {w['stride']}, M = {w['horizon']}, J = {w['contact_horizon']}, "
        f"control frame: {w['control_frame']} |",
        f"| inputs | {', '.join(w['inputs'])} |",
        f"| targets | {', '.join(w['targets'])} |",
        f"| action | {w['action']} |",
        f"| latent dim | {mc['latent_dim']} |",
        f"| encoder / decoder | {mc['encoder_hidden']} / {mc['decoder_hidden']} ({mc['activation']}) |",
        f"| performance predictor | {mc['predictor_hidden'] or 'none'} |",
        f"| loss | MSE + β·KL (β = {tc['beta']}, warm-up {tc['kl_warmup_epochs']} epochs)"
        + (f" + γ·BCE (γ = {tc['gamma']})" if mc["predictor_hidden"] else "") + " |",
        f"| optimiser | AdamW lr {tc['lr']}, weight decay {tc['weight_decay']}, batch {tc['batch_size']}, "
        f"cosine decay to {tc['lr_floor']}·lr |",
        f"| epochs | {training['epochs_run']} of {training['epochs_max']} (best {training['best_epoch']}"
        + (", stopped early" if training["stopped_early"] else "") + ") |",
        f"| training time | {training['wall_time_s']:.0f} s on {training['threads']} CPU threads |",
        f"| drive | {json.dumps(drive, sort_keys=True) if drive else 'not yet analysed'} |",
        "",
        "## Held-out metrics (validation episodes, z = μ)",
        "",
        "| metric | value |",
        "|---|---|",
    ]
    lines += [f"| {k} | {_fmt(v)} |" for k, v in sorted(m.items()) if not k.startswith("nmse.")]
    lines += [
        "",
        "## Use",
        "",
        "```python",
        "import oscdata.model",
        f"m = oscdata.model.load('{config['model_id']}')  # or the path of this directory",
        "mu, logvar = m.model.encode(x)  # x: normalised windows (B, N, Fin)",
        "y = m.model.decode(z, a)        # any z, e.g. with drive dimensions overwritten",
        "```",
        "",
        "Weights are in `model.safetensors`; `config.json` holds the architecture, the window spec, the "
        "feature names and the normalisation statistics; `training.json` the lineage; `metrics.parquet` "
        "the per-epoch losses.",
    ]
    return ModelCard("---\n" + data.to_yaml() + "\n---\n\n" + "\n".join(lines) + "\n").content


def read_card_metadata(path: str | Path) -> dict[str, Any]:
    """The front matter of a model card file."""
    return dict(ModelCard.load(Path(path)).data.to_dict())


def set_drive(path_or_id: str | Path, drive: dict[str, Any] | None, root: str | Path = "models") -> ModelEntry:
    """Fill (or clear) a model's ``drive`` slot in ``config.json`` and re-render its card."""
    entry = resolve(path_or_id, root)
    config = dict(entry.config, drive=drive)
    card = render_model_card(config, entry.training)
    write_json_atomic(entry.path / CONFIG, config)
    write_text_atomic(entry.path / CARD, card)
    return ModelEntry(entry.path)


# -- comparing ------------------------------------------------------------------------------------

def flatten(d: Any, prefix: str = "") -> dict[str, Any]:
    """Nested dicts as ``a.b.c`` keys; lists are kept as values."""
    if not isinstance(d, dict):
        return {prefix: d}
    out: dict[str, Any] = {}
    for k, v in d.items():
        out |= flatten(v, f"{prefix}.{k}" if prefix else str(k))
    return out


def diff_models(a: ModelEntry, b: ModelEntry) -> list[tuple[str, Any, Any]]:
    """(key, value in a, value in b) for every configuration, lineage and metric entry that differs."""
    skip = ("stats.", "features.")

    def view(e: ModelEntry) -> dict[str, Any]:
        t = {k: v for k, v in e.training.items() if k not in ("finished",)}
        return flatten({"config": {k: v for k, v in e.config.items()}, "training": t})

    va, vb = view(a), view(b)
    keys = sorted(set(va) | set(vb))
    return [(k, va.get(k), vb.get(k)) for k in keys
            if va.get(k) != vb.get(k) and not any(k.startswith("config." + s) for s in skip)]


# -- publishing -----------------------------------------------------------------------------------

@dataclass(frozen=True)
class PublishFile:
    """One file of a model repo: its path in the repo, the local file and its size."""

    path_in_repo: str
    local: Path
    size: int


def publish_files(entry: ModelEntry) -> list[PublishFile]:
    """The files a model repo gets, in the Hugging Face model-repo layout (all at the repo root)."""
    out = []
    for f in MODEL_FILES:
        p = entry.path / f
        if not p.is_file():
            raise OscError(f"{entry.path}: model directory is missing {f}")
        out.append(PublishFile(f, p, p.stat().st_size))
    return out


def publish(entry: ModelEntry, repo_id: str, *, to: str | Path | None = None, dry_run: bool = False,
            token: str | None = None, private: bool = False,
            revision: str | None = None) -> tuple[list[PublishFile], str]:
    """Publish a model as a Hugging Face model repo.

    ``to``: write the repo layout into that (new) local directory instead of uploading;
    ``dry_run``: only list what would be written or uploaded. Returns the files and where they
    went (the directory, the commit URL, or a description of the dry run).
    """
    if repo_id.count("/") != 1 or not all(repo_id.split("/")):
        raise OscError(f"repo id {repo_id!r} must look like namespace/name")
    items = publish_files(entry)
    if dry_run:
        where = f"dry run: would write {to}" if to is not None else f"dry run: would upload to {repo_id}"
        return items, where
    if to is not None:
        dest = Path(to)
        if dest.exists() and any(dest.iterdir()):
            raise OscError(f"{dest} already exists and is not empty")
        with atomic_dir(dest) as tmp:
            for it in items:
                shutil.copy2(it.local, tmp / it.path_in_repo)
        return items, str(dest)
    api = HfApi(token=token)
    api.create_repo(repo_id, repo_type="model", private=private, exist_ok=True)
    ops = [CommitOperationAdd(path_in_repo=it.path_in_repo, path_or_fileobj=str(it.local)) for it in items]
    info = api.create_commit(repo_id, ops, repo_type="model", revision=revision,
                             commit_message=f"oscdata model {entry.name}/{entry.model_id}")
    return items, str(getattr(info, "commit_url", repo_id))
