"""Model cards: the Hugging Face ``README.md`` of a model directory, its front matter checked against
``schemas/model-card.schema.json``."""

from __future__ import annotations

import json
from functools import cache
from importlib.resources import files
from pathlib import Path
from typing import Any

import jsonschema
from huggingface_hub import EvalResult, ModelCard, ModelCardData

from ..errors import FormatError
from .files import ModelConfigJSON, TrainingJSON


@cache
def card_schema() -> dict[str, Any]:
    """The JSON Schema of the model card's front matter, as shipped in ``schemas/``."""
    return dict(json.loads(files("oscdata._schemas").joinpath("model-card.schema.json").read_text()))


def card_problems(metadata: dict[str, Any]) -> list[str]:
    """One line per place where card front matter violates the schema."""
    validator = jsonschema.Draft202012Validator(card_schema())
    return [f"model card {'/'.join(str(p) for p in e.absolute_path) or '(root)'}: {e.message}"
            for e in sorted(validator.iter_errors(metadata), key=lambda e: list(e.absolute_path))]


def card_metadata(config: ModelConfigJSON, training: TrainingJSON) -> ModelCardData:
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


def render_model_card(config: ModelConfigJSON, training: TrainingJSON) -> str:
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
