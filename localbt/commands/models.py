"""``localbt models``: list, locate, verify and prepare the GGUF models."""

from __future__ import annotations

import json

import click

from localbt.errors import ModelError
from localbt.llm import presets as m


@click.group("models")
def models() -> None:
    """The packaged models (presets) and your own GGUF files in models/."""


@models.command("list")
@click.option("--format", "fmt", type=click.Choice(["text", "json"]), default="text",
              show_default=True, help="A table, or a JSON list of objects.")
def list_cmd(fmt: str) -> None:
    """Presets, models/*.gguf and models/*.lora.gguf adapters, with prompting style and size."""

    default = m.default_name()
    found: list[dict[str, object]] = []
    for p in m.presets():
        try:
            path = m.preset_path(p, create=False)
            ready = path.is_file()
            where = str(path) if ready else "not prepared (run `localbt models prepare`)"
            size = path.stat().st_size if ready else None
        except Exception as exc:  # noqa: BLE001 - a missing package is a row, not a failure
            ready, where, size = False, str(exc), None
        row: dict[str, object] = {
            "name": p.name, "default": p.name == default, "prompting": p.prompting,
            "bytes": size, "licence": p.licence.split(" (")[0], "file": where,
            "ready": ready, "preset": True}
        if p.base:
            row["base"], row["adapter"] = p.base, p.adapter
            row["file"] = f"{where} + {p.adapter}"
        found.append(row)
    for path in m.user_models():
        found.append({"name": path.stem, "default": path.stem == default,
                      "prompting": m.guess_prompting(path), "bytes": path.stat().st_size,
                      "licence": "(your file)", "file": str(path), "ready": True,
                      "preset": False})
    for path in m.user_adapters():
        name = m.adapter_name(path)
        found.append({"name": name, "default": name == default, "prompting": "completion",
                      "bytes": path.stat().st_size, "licence": "(your adapter)",
                      "file": f"{path} (LoRA adapter)", "ready": True, "preset": False,
                      "adapter": path.name})
    if fmt == "json":
        click.echo(json.dumps(found, indent=2))
        return
    rows = [(("*" if f["default"] else " ") + str(f["name"]), str(f["prompting"]),
             f"{f['bytes'] / 1e6:.0f} MB" if isinstance(f["bytes"], int) else "-",
             str(f["licence"]), str(f["file"])) for f in found]
    header = ("name", "prompting", "size", "licence", "file")
    widths = [max(len(r[i]) for r in [header, *rows]) for i in range(4)]
    click.echo("  ".join(h.ljust(w) for h, w in zip(header, widths)) + "  " + header[4])
    for r in rows:
        click.echo("  ".join(c.ljust(w) for c, w in zip(r, widths)) + "  " + r[4])
    click.echo("(* = default)")


@models.command("path")
@click.argument("name", required=False)
def path_cmd(name: str | None) -> None:
    """Print the GGUF path of the default (or named) model as the last line."""

    model = m.resolve(name)
    click.echo(str(model.path))


@models.command("verify")
def verify_cmd() -> None:
    """Check the sha256 of every packaged model (re-hashing the files)."""

    bad = 0
    for p in m.presets():
        try:
            model = m.resolve(p.name, create=False)
            digest = m.verify(model, fresh=True)
            extra = f" + adapter {p.adapter_sha256}" if p.adapter else ""
            click.echo(f"ok       {p.name}  {digest}{extra}")
        except ModelError as exc:
            bad += 1
            click.echo(f"FAILED   {p.name}: {exc}")
    for path in m.user_models():
        click.echo(f"unknown  {path.stem}  {m.file_sha256(path, fresh=True)} (no recorded sha256)")
    if bad:
        raise ModelError(f"{bad} model(s) failed verification")


@models.command("prepare")
@click.option("--fresh", is_flag=True, help="Re-hash files even when their check is remembered.")
def prepare_cmd(fresh: bool) -> None:
    """Assemble or locate every packaged model and verify it (quick once done)."""

    for model, digest in m.prepare(fresh=fresh):
        click.echo(f"ready  {model.name}  {digest[:16]}  {model.path}")
