"""Every result the README states comes from `docs/headline.json` and holds on a rerun.

How the README marks its figures: a sentence (or part of one, or a code block) that carries
results sits between `<!-- headline: KEY ... -->` and `<!-- /headline -->` (HTML comments, not
rendered). The keys name entries of `docs/headline.json["figures"]`, in the order the span
shows them; each entry's `text` is exactly what the README shows. A span may hold no number
that is not one of its keys' texts (a number is a run of digits not glued to a letter, as in
UR5 or p99). Text outside the spans is free: new sections need no markers unless they quote
results. When the benchmark changes, `smc-pin bench --out docs` rewrites `headline.json` and
the tests below say which README sentence no longer matches.

Chain of checks: README spans == headline.json == headline(bench.json); bench.json is the table
of docs/benchmarks.md; the comparative sentences hold on bench.json; and every figure with a
direction (`better`) is rerun here (quality rows) or in tests/test_targets.py (paper, auto
gains, Cartesian tracking) and fails on a regression of more than `GUARD_MARGIN` (1.5×).
"""

from __future__ import annotations

import json
import re
from collections import defaultdict
from pathlib import Path

import pytest

from smc_pin.benchmarks.headline import fmt3, headline, quality_row
from smc_pin.benchmarks.quality import run_quality

from ._headline import DOCS, FIGURES, HEADLINE, assert_figure

README = Path(__file__).resolve().parent.parent / "README.md"
BENCH = json.loads((DOCS / "bench.json").read_text(encoding="utf-8"))
SPAN = re.compile(r"<!--\s*headline:\s*([\w\s]+?)\s*-->(.*?)<!--\s*/headline\s*-->", re.S)
NUMBER = re.compile(r"(?<![A-Za-z0-9_.])\d+(?:\.\d+)*(?:e[+-]?\d+)?")
GUARDED_IN_TEST_TARGETS = {
    "paper_tv_ratio_joint1",
    "paper_tv_ratio_joint2",
    "auto_worst_rms_deg",
    "track_position_rms_mm",
    "track_orientation_rms_deg",
}


def _spans(text: str) -> list[tuple[list[str], str]]:
    return [(keys.split(), body) for keys, body in SPAN.findall(text)]


def _find(body: str, want: str, start: int) -> int:
    """The first occurrence of `want` at or after `start` that is not part of a longer number."""
    at = body.find(want, start)
    while at >= 0:
        before = body[at - 1] if at else " "
        after = body[at + len(want) : at + len(want) + 2]
        glued = (want[0].isdigit() and (before.isalnum() or before in "._")) or (
            want[-1].isdigit() and (after[:1].isdigit() or re.match(r"\.\d", after))
        )
        if not glued:
            return at
        at = body.find(want, at + 1)
    return -1


def check_span(keys: list[str], body: str, figures: dict) -> None:
    """The span's numbers are exactly its keys' texts, in order."""
    cursor = 0
    for key in keys:
        assert key in figures, f"README names {key!r}, which docs/headline.json lacks"
        want = figures[key]["text"]
        at = _find(body, want, cursor)
        assert at >= 0, f"README span {keys}: {key} = {want!r} not found in {body[cursor:]!r}"
        stray = NUMBER.findall(body[cursor:at])
        assert not stray, f"README span {keys}: {stray} before {key} are not in headline.json"
        cursor = at + len(want)
    stray = NUMBER.findall(body[cursor:])
    assert not stray, f"README span {keys}: {stray} at the end are not in headline.json"


def test_readme_figures_are_the_generated_ones():
    spans = _spans(README.read_text(encoding="utf-8"))
    assert len(spans) >= 10, "the README's figures are marked (see this module's docstring)"
    for keys, body in spans:
        check_span(keys, body, FIGURES)
    quoted = {key for keys, _ in spans for key in keys}
    missing = sorted(set(FIGURES) - quoted)
    assert not missing, f"docs/headline.json figures the README does not quote: {missing}"


def test_span_check_catches_a_changed_or_extra_number():
    figures = {"a": {"text": "0.403"}, "b": {"text": "3.04"}, "u": {"text": "1.5"}}
    check_span(["u", "a", "b"], "1.5 kg: 0.403° against 3.04° on UR5 (p99)", figures)
    for body in (
        "1.5 kg: 0.43° against 3.04°",  # a changed figure
        "1.5 kg: 0.4031° against 3.04°",  # a longer number that starts alike
        "1.5 kg: 0.403° against 3.04° and 7 more",  # a number with no key
        "1.5 kg: 3.04° against 0.403°",  # swapped
    ):
        with pytest.raises(AssertionError):
            check_span(["u", "a", "b"], body, figures)


def test_headline_json_is_generated_from_bench_json():
    regenerated = json.loads(json.dumps(headline(BENCH), ensure_ascii=False))
    assert regenerated == HEADLINE, "run `smc-pin bench --headline-only --out docs`"
    assert not BENCH["quick"], "docs/ holds a full run"


def test_benchmarks_md_shows_bench_json():
    markdown = (DOCS / "benchmarks.md").read_text(encoding="utf-8")
    assert BENCH["machine"] in markdown
    for r in BENCH["quality"]:
        cells = [fmt3(r[k]) for k in ("rms", "max")]
        line = (
            f"| {r['case']} | {r['payload_kg']:g} | {'yes' if r['friction'] else 'no'} | "
            f"{r['controller']} | {cells[0]} {r['unit']} | {cells[1]} {r['unit']} | "
            f"{fmt3(r['peak_torque'])} | {fmt3(r['chattering'])} | {fmt3(r['energy'])} |"
        )
        assert line in markdown, line
    for t in BENCH["targets"]:
        assert f"| {t['target']} | {t['measured']} | {'yes' if t['met'] else 'no'} |" in markdown


def _rms(case, kg, friction, ctrl):
    return quality_row(BENCH["quality"], case, kg, friction, ctrl)["rms"]


def test_comparative_sentences_agree_with_the_table():
    readme = " ".join(README.read_text(encoding="utf-8").split())  # lines rewrapped freely
    paper = "su_leung_2link, paper trajectory"
    # "beats computed torque on the nominal model in 25 of the 25 such cases"
    assert "beats computed torque on the nominal model" in readme
    assert FIGURES["ct_wins"]["value"] == FIGURES["ct_cases"]["value"] > 0
    # "... and a classic SMC whose fixed bounds were sized too small" (0.5 kg for a 1.5 kg load)
    assert "sized too small" in readme
    assert FIGURES["paper_classic_sized_kg"]["value"] < FIGURES["paper_load_kg"]["value"]
    for friction in (False, True):
        assert _rms(paper, 3.0, friction, "SMC bound estimation") < _rms(
            paper, 3.0, friction, "classic SMC"
        )
    # "elsewhere it is on a par with, or behind, well-tuned adaptive or fixed-bound laws"
    assert "on a par with, or behind" in readme
    assert FIGURES["ratio_min"]["value"] < 1.0 < FIGURES["ratio_max_above"]["value"]
    assert FIGURES["panda_1kg_smc_rms_deg"]["value"] > FIGURES["panda_1kg_sl_rms_deg"]["value"]
    # "without payload or friction computed torque with the exact model beats it on the
    # paper arm and in Cartesian space on both arms"
    assert "computed torque with the exact model beats it" in readme
    assert _rms(paper, 0.0, False, "computed torque") < _rms(
        paper, 0.0, False, "SMC bound estimation"
    )
    for arm in ("ur5", "panda"):
        case = f"{arm}, Cartesian circle (pose)"
        assert _rms(case, 0.0, False, "task computed torque") < _rms(
            case, 0.0, False, "SMC bound estimation"
        )
    # "its control is *not* smaller than with fixed bounds"
    assert "*not* smaller" in readme
    assert (
        FIGURES["paper_load_smc_peak_nm"]["value"] > FIGURES["paper_load_classic_peak_nm"]["value"]
    )
    assert (
        FIGURES["paper_load_smc_energy_j"]["value"]
        > FIGURES["paper_load_classic_energy_j"]["value"]
    )
    # "N of the M timing targets held in that run (missed: ...)"
    missed = [t for t in BENCH["targets"] if not t["met"]]
    assert FIGURES["targets_total"]["value"] - FIGURES["targets_met"]["value"] == len(missed)


def test_every_guarded_figure_has_a_rerun():
    guarded = {key for key, fig in FIGURES.items() if fig["better"] is not None}
    by_quality_rerun = {key for key in guarded if FIGURES[key]["source"] is not None}
    assert guarded == by_quality_rerun | GUARDED_IN_TEST_TARGETS


def _groups():
    groups = defaultdict(set)
    for fig in FIGURES.values():
        src = fig["source"]
        if fig["better"] is not None and src is not None:
            groups[(src["case"], src["payload_kg"], src["friction"])].add(src["controller"])
    return groups


@pytest.fixture(scope="module")
def reruns():
    """The quality rows behind the guarded figures, rerun at full length (about 40 s)."""
    rows = []
    for (case, kg, friction), controllers in sorted(_groups().items()):
        got, _ = run_quality(
            payloads=[kg], cases=[case], frictions=[friction], controllers=sorted(controllers)
        )
        rows += [r.as_dict() for r in got]
    return rows


@pytest.mark.parametrize(
    "key",
    sorted(k for k, f in FIGURES.items() if f["better"] is not None and f["source"] is not None),
)
def test_documented_quality_figure_holds_on_rerun(reruns, key):
    src = FIGURES[key]["source"]
    row = quality_row(reruns, src["case"], src["payload_kg"], src["friction"], src["controller"])
    assert not row["diverged"], row
    assert_figure(key, row[src["field"]])
