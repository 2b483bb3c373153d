"""LoRA training of the packaged model on the KB's own procedures, resumable and reproducible.

One optimizer step sums the gradients of ``accumulation`` pairs, each forwarded alone (no
padding). The loss is the answer tokens' cross-entropy only, and the output layer (262k tokens
wide for Gemma 3, most of a forward pass's cost) is applied at the answer positions alone.

A run's identity is the hash of what it is made from (base model sha256, the pairs' hash, the
settings): its work folder ``<cache>/training/<id>/`` holds the checkpoint written every
``checkpoint_every`` steps, so a killed run started again with the same inputs resumes where
the last checkpoint left it, and ends with the same adapter bytes as an uninterrupted run
(same machine kind and thread count: float sums are not associative across thread counts).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import random
import resource
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from localbt import config
from localbt.errors import ModelError, UsageError
from localbt.files import atomic_write_text
from localbt.training.settings import TrainSettings

if TYPE_CHECKING:
    from localbt.llm.presets import ModelFile

ProgressHook = Callable[[str], None]
#: With the pipeline's best-of-k and holdout margin, retrieval this deep always leaves
#: ``sources_per_entry`` neighbours of other tasks.
NEIGHBOUR_DEPTH = 12
#: How deep retrieval goes when ``source_below`` skips the close neighbours: on the shipped KB
#: every entry's first far neighbour is among its first nine of other tasks (2026-12-25).
FAR_NEIGHBOUR_DEPTH = 48
#: How deep retrieval goes for ``source_order="learned"``: the ranker re-orders the first
#: ``source_ranker.DEPTH`` neighbours of other tasks, so it needs that many after holdout.
LEARNED_NEIGHBOUR_DEPTH = 24
CHECKPOINT = "checkpoint.pt"
FORMAT = "localbt.training/1"


@dataclass
class TrainResult:
    """Where the adapter went, and the run's manifest (also written beside it)."""

    adapter: Path
    manifest: dict[str, Any]
    resumed_from: int = 0
    losses: list[float] = field(default_factory=list)


def _say(progress: ProgressHook | None, line: str) -> None:
    if progress is not None:
        progress(line)


def _schedule(step: int, total: int, warmup: int) -> float:
    """Learning-rate factor: linear warm-up, then linear decay to 0 at ``total``."""
    if warmup and step < warmup:
        return (step + 1) / warmup
    return max(0.0, (total - step) / max(1, total - warmup))


def pair_order(n: int, settings: TrainSettings) -> list[int]:
    """Indices of the pairs in training order: one seeded shuffle per epoch, then cut to
    ``max_pairs`` per pass and to ``epochs`` passes (a fraction is a partial last pass)."""
    base = list(range(n))
    random.Random(settings.seed).shuffle(base)
    if settings.max_pairs is not None:
        base = base[: settings.max_pairs]
    visits = max(1, math.ceil(len(base) * settings.epochs))
    order: list[int] = []
    epoch = 0
    while len(order) < visits:
        perm = list(base)
        if epoch:
            random.Random(settings.seed + epoch).shuffle(perm)
        order.extend(perm)
        epoch += 1
    return order[:visits]


def run_id(base_sha256: str, pairs_sha256: str, settings: TrainSettings) -> str:
    blob = json.dumps(
        {"base": base_sha256, "pairs": pairs_sha256, "settings": settings.as_dict()},
        sort_keys=True,
    )
    return hashlib.sha256(blob.encode("utf-8")).hexdigest()


def answer_loss(model: Any, ids: Any, prompt_len: int) -> Any:
    """Mean cross-entropy of the answer tokens given everything before them."""
    import torch.nn.functional as F

    causal = model.get_base_model()
    hidden = causal.model(input_ids=ids[None, :]).last_hidden_state[0]
    h = hidden[prompt_len - 1 : ids.shape[0] - 1]
    logits = causal.lm_head(h)
    cap = getattr(causal.config, "final_logit_softcapping", None)
    if cap:
        logits = (logits / cap).tanh() * cap
    return F.cross_entropy(logits.float(), ids[prompt_len:])


def _lora_state(model: Any) -> dict[str, Any]:
    return {k: v.detach().clone() for k, v in model.named_parameters() if v.requires_grad}


def _save_checkpoint(
    path: Path, step: int, model: Any, optimizer: Any, losses: list[float]
) -> None:
    import torch

    tmp = path.with_name(f".{path.name}.tmp")
    torch.save(
        {
            "step": step,
            "lora": _lora_state(model),
            "optimizer": optimizer.state_dict(),
            "losses": losses,
        },
        tmp,
    )
    with open(tmp, "rb+") as fh:
        os.fsync(fh.fileno())
    os.replace(tmp, path)


def plain_model(model: ModelFile) -> ModelFile:
    """The model an adapter is trained on: ``model`` itself, or, when it already carries an
    adapter (the default preset, ``gemma-3-270m-kb``, does), the plain model under it. A new
    adapter replaces the old one, it is not stacked on it."""
    from localbt.llm import presets

    if model.adapter is None:
        return model
    under = model.preset.base if model.preset is not None and model.preset.base else None
    if under is None and model.preset is not None:
        under = model.preset.name  # an adapter file in models/: its base preset
    if under is None:
        raise UsageError(f"model {model.name}: cannot tell the plain model under its adapter")
    return presets.resolve(under)


def train(
    out: str | os.PathLike[str],
    *,
    model: str | None = None,
    kb_dir: str | os.PathLike[str] | None = None,
    settings: TrainSettings | None = None,
    holdout: bool = True,
    work_dir: str | os.PathLike[str] | None = None,
    progress: ProgressHook | None = None,
    stop_after: int | None = None,
) -> TrainResult:
    """Train a LoRA adapter of ``model`` (a completion preset or GGUF; default the default
    model) on the pairs of ``kb_dir`` (default the shipped KB) and write it to ``out``.

    ``holdout`` leaves out every entry whose task is an evaluation task
    (``localbt.training.holdout``). ``stop_after``: stop (with a checkpoint) after that many
    optimizer steps, as a kill would; the next call resumes."""
    from localbt.kb.retrieve import get_retriever
    from localbt.kb.store import load_kb
    from localbt.llm import presets
    from localbt.training.holdout import held_out_ids
    from localbt.training.pairs import build_pairs, learned_order, rank_neighbours

    settings = settings or TrainSettings()
    out_path = Path(out)
    if out_path.suffix != ".gguf":
        raise UsageError(f"adapter file {out_path} must end with .gguf")
    base = plain_model(presets.resolve(model))
    if base.prompting != "completion":
        raise UsageError(
            f"model {base.name} is prompted through a chat template; training covers completion "
            "(base) models, whose prompt is the pipeline's Phase-Step text as it is"
        )
    base_sha = presets.verify(base)
    kb = load_kb(kb_dir)
    entries = list(kb)
    held = held_out_ids(entries) if holdout else {}
    _say(progress, f"knowledge base {kb.path}: {len(entries)} entries, {len(held)} held out")
    import torch

    # The encoder's one-text forward passes run on one thread: on two, the threads spin at
    # their barriers and each query costs tens of times more CPU (docs/benchmarks.md).
    torch.set_num_threads(1)
    depth = NEIGHBOUR_DEPTH if settings.source_below is None else FAR_NEIGHBOUR_DEPTH
    if settings.source_order == "learned":
        depth = max(depth, LEARNED_NEIGHBOUR_DEPTH)
    retriever = get_retriever(kb_dir)
    ranked = rank_neighbours(entries, retriever, depth)
    if settings.source_order == "learned":
        _say(progress, "putting every entry's neighbours in the source ranker's order")
        ranked = learned_order(entries, ranked, retriever, held_out=held)
    pairset = build_pairs(
        entries,
        ranked,
        held_out=held,
        sources_per_entry=settings.sources_per_entry,
        source_below=settings.source_below,
    )
    if not pairset.pairs:
        raise UsageError(f"knowledge base {kb.path} gives no training pair")

    from localbt.training.base import LlamaTokenizer

    tokenizer = LlamaTokenizer(base.path)
    tokenized = [tokenizer.pair(p.prompt, p.answer) for p in pairset.pairs]
    tokenizer.close()
    keep = [i for i, t in enumerate(tokenized) if len(t.ids) <= settings.max_tokens]
    too_long = len(tokenized) - len(keep)
    order = [keep[i] for i in pair_order(len(keep), settings)]
    steps_total = math.ceil(len(order) / settings.accumulation)
    identity = run_id(base_sha, pairset.digest(), settings)
    work = (
        Path(work_dir) if work_dir is not None else config.cache_dir() / "training" / identity[:16]
    )
    work.mkdir(parents=True, exist_ok=True)
    ckpt = work / CHECKPOINT
    _say(
        progress,
        f"{len(pairset.pairs)} pairs ({too_long} over {settings.max_tokens} tokens left out), "
        f"{len(order)} pair passes in {steps_total} optimizer steps; work folder {work}",
    )

    from localbt.training.base import load_trainable, with_lora

    torch.manual_seed(settings.seed)
    torch.use_deterministic_algorithms(True)
    began = time.monotonic()
    causal = load_trainable(base.path, threads=settings.threads)
    net, first = with_lora(causal, settings)
    n_layers = int(causal.config.num_hidden_layers)
    _say(progress, f"base model {base.name} read for training ({time.monotonic() - began:.0f} s)")
    params = [p for p in net.parameters() if p.requires_grad]
    optimizer = torch.optim.AdamW(params, lr=settings.learning_rate, weight_decay=0.0)

    start, losses = 0, []
    if ckpt.is_file():
        state = torch.load(ckpt, weights_only=True)
        named = dict(net.named_parameters())
        with torch.no_grad():
            for k, v in state["lora"].items():
                if k not in named:
                    raise ModelError(f"checkpoint {ckpt} does not fit this run ({k})")
                named[k].copy_(v)
        optimizer.load_state_dict(state["optimizer"])
        start, losses = int(state["step"]), list(state["losses"])
        _say(progress, f"resumed from {ckpt} at step {start}/{steps_total}")

    bf16 = settings.precision == "bfloat16"
    tokens_done, t0 = 0, time.monotonic()
    done = start
    try:
        for step in range(start, steps_total):
            factor = _schedule(step, steps_total, settings.warmup_steps)
            for group in optimizer.param_groups:
                group["lr"] = settings.learning_rate * factor
            batch = order[step * settings.accumulation : (step + 1) * settings.accumulation]
            step_loss = 0.0
            for index in batch:
                pair = tokenized[index]
                ids = torch.tensor(pair.ids, dtype=torch.long)
                with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
                    loss = answer_loss(net, ids, pair.prompt_len)
                (loss / len(batch)).backward()
                step_loss += float(loss.detach()) / len(batch)
                tokens_done += len(pair.ids)
            optimizer.step()
            optimizer.zero_grad(set_to_none=True)
            losses.append(round(step_loss, 6))
            done = step + 1
            if done % settings.checkpoint_every == 0 or done == steps_total:
                _save_checkpoint(ckpt, done, net, optimizer, losses)
            spent = time.monotonic() - t0
            rate = tokens_done / spent if spent > 0 else 0.0
            eta = spent / (done - start) * (steps_total - done)
            _say(
                progress,
                f"step {done}/{steps_total} loss {step_loss:.3f} ({rate:.0f} tokens/s, "
                f"ETA {eta / 60:.1f} min)",
            )
            if stop_after is not None and done - start >= stop_after and done < steps_total:
                _save_checkpoint(ckpt, done, net, optimizer, losses)
                raise ModelError(f"training stopped after step {done} (checkpoint {ckpt})")
    except KeyboardInterrupt:
        # The weights and the optimizer are those of the last finished step: keep them.
        if done > start:
            _save_checkpoint(ckpt, done, net, optimizer, losses)
            _say(progress, f"interrupted after step {done}: the same command resumes there")
        raise

    manifest = {
        "format": FORMAT,
        "run": identity,
        "base_model": {"name": base.name, "file": base.path.name, "sha256": base_sha},
        # As the pipeline's manifests say it: no machine's absolute path for the shipped KB.
        "kb": {
            "path": str(kb_dir) if kb_dir is not None else "kb/",
            "content_hash": kb.content_hash,
            "entries": len(entries),
        },
        "pairs": {
            "count": len(pairset.pairs),
            "used": len(keep),
            "sha256": pairset.digest(),
            "too_long": too_long,
            "unreadable": len(pairset.unreadable),
            "inexpressible": len(pairset.inexpressible),
            # (target, source) KB ids of every pair trained on: what the adapter has seen.
            "trained_on": sorted(
                {(pairset.pairs[i].target, pairset.pairs[i].source) for i in order}
            ),
        },
        "held_out": pairset.held_out,
        "settings": settings.as_dict(),
        "layers": [first, n_layers],
        "steps": steps_total,
        "final_loss": losses[-1] if losses else None,
        "versions": _versions(),
    }
    metadata = {
        "base_model": base.name,
        "base_sha256": base_sha,
        "kb_content_hash": kb.content_hash,
        "pairs_sha256": pairset.digest(),
        "run": identity,
        "settings": settings.as_dict(),
        "held_out": sorted(pairset.held_out),
    }
    from localbt.training.adapter import write_adapter

    lora = {k: v for k, v in net.named_parameters() if v.requires_grad}
    write_adapter(
        out_path,
        lora,
        architecture=_architecture(base.path),
        alpha=settings.alpha,
        metadata=metadata,
    )
    manifest["adapter"] = {"file": out_path.name, "sha256": presets.sha256_file(out_path)}
    spent = time.monotonic() - t0
    # This run's own cost (a resumed run counts only the steps it made itself).
    manifest["cost"] = {
        "steps_run": steps_total - start,
        "tokens": tokens_done,
        "seconds": round(spent, 1),
        "tokens_per_second": round(tokens_done / spent, 1) if spent > 0 else None,
        "peak_rss_mb": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024),
        "threads": settings.threads,
    }
    atomic_write_text(
        manifest_path(out_path), json.dumps(manifest, indent=2, sort_keys=True) + "\n"
    )
    _say(progress, f"adapter written: {out_path} (manifest {manifest_path(out_path).name})")
    return TrainResult(out_path, manifest, start, losses)


def manifest_path(adapter: Path) -> Path:
    """``x.lora.gguf`` -> ``x.lora.json``: the run's manifest beside its adapter."""
    return adapter.with_suffix(".json")


def _architecture(gguf_path: Path) -> str:
    import gguf

    reader = gguf.GGUFReader(str(gguf_path))
    field = reader.fields["general.architecture"]
    return bytes(field.parts[field.data[0]]).decode("utf-8")


def _versions() -> dict[str, str]:
    from importlib import metadata

    out = {}
    for name in ("torch", "transformers", "peft", "gguf", "llama-cpp-python"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "missing"
    return out
