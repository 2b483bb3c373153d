"""Skill-palette figures of generated trees: distinct leaf IDs, leaves with ports, leaves no
palette skill covers (docs/construction.md, "Skill palette").

    PYTHONPATH=$PWD .venv/bin/python scripts/palette_figures.py TREE.json [TREE.json ...] [--profile FILE]
"""

from __future__ import annotations

import argparse
import sys

from localbt.construction.palette import default_palette, load_palette
from localbt.formats.btcpp_nodes import assign_ids
from localbt.formats.treejson import read_tree
from localbt.tree import leaves


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("trees", nargs="+")
    ap.add_argument("--profile", default=None, help="palette file (default: the default palette)")
    args = ap.parse_args(argv)
    palette = load_palette(args.profile) if args.profile else default_palette()
    skill_ids = {s.id for s in palette.skills}
    ids: set[str] = set()
    total = with_ports = covered = 0
    for path in args.trees:
        tree = read_tree(path)
        derived = assign_ids(tree.root)
        for leaf in leaves(tree.root):
            ident = leaf.id or derived[(leaf.type, leaf.name)]
            ids.add(ident)
            total += 1
            with_ports += bool(leaf.ports)
            covered += ident in skill_ids
    print(f"trees: {len(args.trees)}  leaves: {total}  distinct leaf IDs: {len(ids)}")
    print(f"leaves with ports: {with_ports} ({with_ports / max(total, 1):.1%})")
    print(f"leaves bound to palette {palette.name!r}: {covered} ({covered / max(total, 1):.1%})")
    print("IDs:", ", ".join(sorted(ids)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
