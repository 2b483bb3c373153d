"""Fuzzed round trips: a valid tree survives JSON -> XML -> JSON, through the commands a user runs.

``validate`` accepts the tree file; ``export --to xml`` writes it; ``export --to json`` of that
XML gives back the same tree: every node, type, name, port and category, and each leaf that had
no ID carries the ID the XML gave it (BehaviorTree.CPP needs one). XML has no place for the JSON
document's metadata (source, id, domain, description, unknown keys), nor for a task other than
the root's name: the task is compared when the root is named after it, as in every tree localbt
writes. A second round trip changes nothing at all, byte for byte
(``fuzz_strategies.check_roundtrip``).
"""

from __future__ import annotations

from fuzz_strategies import KINDS
from test_fuzz_inputs import fuzz_test

test_fuzz_a_valid_tree_survives_json_xml_json = fuzz_test(KINDS["roundtrip"])
