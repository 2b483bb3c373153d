"""The figures the paper reports (Cao & Lee, Tables 4 and 5), printed beside ours.

Keyed prompt -> model -> measure; the paper evaluated text-davinci-003 and ChatGPT only.
"""

from __future__ import annotations

from collections.abc import Mapping

#: Paper Table 4 (all 30 targets).
PAPER_TABLE4: Mapping[str, Mapping[str, Mapping[str, float]]] = {
    "ps-none": {"text-davinci-003": {"R": 0.12, "N_total": 5.67},
                "ChatGPT": {"R": 0.22, "N_total": 6.90}},
    "ps-wheel": {"text-davinci-003": {"R": 0.65, "N_total": 7.80},
                 "ChatGPT": {"R": 0.60, "N_total": 9.77}},
    "ps-desktop": {"text-davinci-003": {"R": 0.93, "N_total": 8.80},
                   "ChatGPT": {"R": 0.66, "N_total": 9.13}},
}
#: Paper Table 5 (the 15 assembly targets).
PAPER_TABLE5: Mapping[str, Mapping[str, Mapping[str, float]]] = {
    "ps-wheel": {"text-davinci-003": {"N_mate": 1.87, "N_total": 7.80},
                 "ChatGPT": {"N_mate": 3.20, "N_total": 10.80}},
    "ps-desktop": {"text-davinci-003": {"N_mate": 5.33, "N_total": 8.87},
                   "ChatGPT": {"N_mate": 5.73, "N_total": 10.00}},
}
PAPER_MODELS: tuple[str, ...] = ("text-davinci-003", "ChatGPT")
