"""Findings: what a run noticed, as records a person can read grouped, ranked and short.

A :class:`Finding` is one thing a run noticed about a study: its ``kind`` (a short name
shared by every finding of the same sort, e.g. ``channel-from-unit``), its ``severity``
(``problem``: a number may be wrong; ``note``: something ligfit assumed; ``info``: what was
done), the specimens it concerns, the message and the fix.  The analysis collects them once
per run (:func:`ligfit.pipeline.run_findings`); ``findings.csv`` lists them, and the
report's Checks box and the terminal show them grouped by kind (:func:`grouped`): one line
per kind with its specimens, problems first, identical messages of several specimens merged.

The messages come from the steps that notice them (reading, properties, group sanity, the
fit) as sentences; :func:`classify` gives each its kind, severity and fix from
:data:`RULES`, so that a sentence is written once, where the step knows its numbers.  A
sentence no rule knows is a ``problem`` of its own kind (shown, never hidden in a fold).

Standard library only (the command line imports it before any heavy module).
"""

from __future__ import annotations

import os
import re
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

#: the severities, most serious first (the order of every listing)
SEVERITIES = ("problem", "note", "info")

#: the columns of ``findings.csv``, each with its meaning (file-formats.md "Outputs")
FINDINGS_COLUMNS: tuple[tuple[str, str], ...] = (
    ("severity", "problem (a number may be wrong), note (what ligfit assumed) or info "
                 "(what was done)"),
    ("kind", "the sort of finding, the same for every finding of that sort "
             "(e.g. channel-from-unit, implausible-area)"),
    ("specimens", "the specimens it concerns, ';'-separated (empty: the whole study)"),
    ("message", "what was noticed, with the numbers"),
    ("fix", "what to do about it (empty when nothing is needed)"),
)


@dataclass(frozen=True)
class Finding:
    """One thing a run noticed.

    Attributes
    ----------
    kind : str
        The sort of finding (:data:`RULES`), shared by every finding of that sort.
    severity : {"problem", "note", "info"}
        ``problem``: a number may be wrong; ``note``: what was assumed; ``info``: what was
        done.
    specimens : tuple of str
        The specimens it concerns, in the study's order (empty: the whole study).
    message : str
        What was noticed.
    fix : str
        What to do about it (``""`` when nothing is needed).
    """

    kind: str
    severity: str
    specimens: tuple[str, ...]
    message: str
    fix: str = ""

    def line(self) -> str:
        """The finding as one sentence: ``"C3: message — fix"``."""
        who = ", ".join(self.specimens)
        return (f"{who}: " if who else "") + self.message + (f" — {self.fix}" if self.fix
                                                             else "")


@dataclass(frozen=True)
class Rule:
    """How the sentences of one kind of finding are recognised and shown.

    Attributes
    ----------
    kind, severity : str
        As in :class:`Finding`.
    pattern : str
        A regular expression searched in the sentence.
    title : str or callable
        The group's text when its findings say different things (a callable receives the
        matches of every finding of the group).
    fix : str
        The fix when the sentence does not carry one after its last ': '; the part of the
        sentence from ``split`` on is taken as the fix.
    split : str
        Where the sentence's own fix starts (a regular expression; empty: not split).
    """

    kind: str
    severity: str
    pattern: str
    title: str | Callable[[Sequence[re.Match[str]]], str]
    fix: str = ""
    split: str = ""
    regex: re.Pattern[str] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "regex", re.compile(self.pattern))


def _roles(ms: Sequence[re.Match[str]]) -> str:
    units = list(dict.fromkeys(m.group("unit") for m in sorted(
        ms, key=lambda m: int(m.group("column")))))
    return f"channel names not recognised; roles taken from their units ({', '.join(units)})"


def _close_groups(ms: Sequence[re.Match[str]]) -> str:
    return "groups of nearly equal value (within 15 %) kept apart: " + "; ".join(
        dict.fromkeys(f"{m.group('a')} and {m.group('b')}" for m in ms))


def _single(ms: Sequence[re.Match[str]]) -> str:
    return "groups of one specimen: no pairwise test with them"


#: the kinds of finding ligfit knows, first match wins
RULES: tuple[Rule, ...] = (
    Rule("channel-from-unit", "note",
         r"column (?P<column>\d+) '(?P<name>.*?)' taken as (?P<role>\w+) from its unit "
         r"'(?P<unit>.*?)'",
         _roles, "name them in [import] columns (ligfit inspect shows the roles)",
         r": check the roles with"),
    Rule("unit-assumed", "note", r"^no unit given for (?P<role>\w+) column",
         "no unit given for a column; its base unit assumed",
         "set it in [import.units]"),
    Rule("computed-from-stress", "note", r"computed from stress and strain with A = ",
         "force and elongation computed from stress and strain with a stated area and "
         "length", "give area_mm2 and length_mm in the sheet"),
    Rule("computed-from-strain", "note", r"^elongation computed from strain with L0",
         "elongation computed from strain with a stated length", "check length_mm"),
    Rule("rows-dropped", "info", r"rows with missing values were dropped",
         "rows with missing values dropped"),
    Rule("metadata-cells", "info", r"^cells beside the table",
         "cells beside the table read as metadata or ignored"),
    Rule("not-failure-test", "info", r"not a failure test",
         "not failure tests: no failure properties reported",
         "declare the protocol column if that is wrong"),
    Rule("protocol-disagrees", "problem", r"^the sheet's protocol '.*' and the record disagree",
         "the sheet's protocol and the record disagree", "check the protocol column",
         r": check the protocol column"),
    Rule("sheet-export-disagree", "note", r"in the sheet and .* from the export .*disagree",
         "the sheet and the export state different geometry; the sheet's value is used"),
    Rule("sheet-values-disagree", "note", r"in the sheet disagree",
         "two columns of the sheet disagree"),
    Rule("same-curve-file", "problem", r"^specimens .* read the same curve file",
         "specimens read the same curve file", "fix the sheet's file column",
         r": a copy-paste slip"),
    Rule("close-groups", "problem",
         r"^groups (?P<a>\S+)(?: s⁻¹)? and (?P<b>\S+)(?: s⁻¹)? of .* are within",
         _close_groups, "fix the value in the sheet or add a group column",
         r": did you mean one group\?"),
    Rule("single-specimen-groups", "note", r"group\(s\) of .* with one specimen", _single),
    Rule("implausible-area", "problem", r"^implausible area_mm2",
         "cross-sectional area far from the study's median",
         "check area_mm2 in the sheet"),
    Rule("implausible-length", "problem", r"^implausible length_mm",
         "resting length far from the study's median", "check length_mm in the sheet"),
    Rule("implausible-failure-strain", "problem", r"^implausible failure strain",
         "implausible failure strain", "check the elongation unit and length_mm"),
    Rule("implausible-modulus", "problem", r"^implausible Young's modulus",
         "implausible Young's modulus", "check the force and elongation units and the "
         "geometry"),
    Rule("implausible-stress", "problem", r"^implausible failure stress",
         "implausible failure stress", "check the force unit and area_mm2"),
    Rule("implausible-linear-region", "problem", r"^implausible linear region",
         "linear region fits poorly", "set the region by hand (linear_start_mm, "
         "linear_end_mm)", r"; noisy record, wrong channel, or set"),
    Rule("implausible-early-failure", "problem", r"^implausible early failure",
         "failure point early in the record", "check the QA figure or set failure_mm by hand"),
    Rule("implausible-manual-failure", "problem", r"^implausible manual failure point",
         "a failure point set by hand far below the peak", "check failure_mm in the "
         "overrides"),
    Rule("no-failure-drop", "note", r"^no failure drop",
         "no failure drop: failure taken at the maximum force",
         "declare protocol 'subfailure' if the test stopped before failure"),
    Rule("zero-after-dropout", "problem", r"^the force fell below the zero threshold",
         "the force fell to zero while loading; the load-bearing zero placed after it",
         "if that was a dropout or a grip slip, set zero_mm by hand (overrides)",
         r"; if that was a signal dropout"),
    Rule("dropouts-ignored", "note", r"^signal dropout\(s\) below the zero threshold",
         "signal dropouts inside the loading ramp ignored for the load-bearing zero"),
    Rule("drop-not-failure", "note", r"^a drop of more than .* followed by higher forces",
         "a force drop followed by higher forces not taken as the failure",
         "check the QA figure, or set failure_mm by hand", r": not taken as the failure"),
    Rule("manual-values", "info",
         r"^manual values: |^failure point set by hand|^load-bearing zero set by hand",
         "values set by hand"),
    Rule("manual-region-clipped", "note", r"^the manual linear region .* reaches beyond",
         "a manual linear region reaches beyond the loading curve; clipped to it"),
    Rule("curved-linear-region", "problem", r"^curved linear region: ",
         "the linear region is curved: the stiffness depends on where it is taken",
         "look at the QA figure; set linear_method, force_band or the region by hand",
         r": set linear_method"),
    Rule("rate-disagrees-record", "problem",
         r"^strain_rate_per_s \S+ \(crosshead .*\) and the record's own crosshead speed",
         "the sheet's strain rate and the record's own crosshead speed disagree",
         "fix strain_rate_per_s in the sheet (fits use the measured history)",
         r": a typo in the sheet\?"),
    Rule("preload", "problem", r"^the curve starts above the zero-force threshold",
         "the curve starts loaded: a preload, or a load cell not zeroed",
         "check the QA figure; re-zero the export if the load cell was not zeroed",
         r": a preload, or"),
    Rule("force-offset", "problem", r"^implausible force offset",
         "the force reads an offset before loading: every force is off by it",
         "re-zero the export or shift it", r"; re-zero the export"),
    Rule("zero-in-noise", "problem", r"^the zero-force threshold \(.*\) is within",
         "the zero-force threshold lies in the force noise: the load-bearing zero may be late",
         "raise zero_force_N or zero_force_fraction", r"; raise zero_force_N"),
    Rule("spikes-excluded", "note", r"^one-sample force spike\(s\) above the curve excluded",
         "one-sample force spikes excluded from the failure point",
         "check the QA figure, or set failure_mm by hand", r"; a glitch of the load cell"),
    Rule("offset-yield-noisy", "note", r"^offset yield: the force noise",
         "offset yield located on the smoothed force (noise large against the offset)",
         "check it on the QA figure, or raise yield_offset", r": check it on the QA figure"),
    Rule("signs-flipped", "note", r"^force and elongation were negative",
         "negative force and elongation read as tension: signs flipped"),
    Rule("stretch-column", "note", r"is a stretch L/L0: converted to strain",
         "a stretch column converted to strain (stretch − 1)"),
    Rule("subfailure-stiffness", "note", r"^subfailure record \(test stopped at",
         "sub-failure records: stiffness and modulus over the top of the loading ramp (no "
         "linear region past the toe)"),
    Rule("protocol-properties", "info", r"^(relaxation|creep|cyclic|load-unload|ramps) "
         r"record: no failure properties",
         "records of a protocol without failure: no failure properties"),
    Rule("offset-yield-none", "note", r"^offset yield: the curve never meets",
         "offset yield not reached; yield taken at failure"),
    Rule("prony-negative-weight", "problem", r"^the two-term Prony fit has a negative",
         "negative or non-physical Prony weight: tau1_s, tau2_s are not material constants",
         "check the hold (drift, a slipping grip)", r"; check the hold"),
    Rule("prony-not-converged", "problem", r"^the two-term Prony fit of the relaxation did",
         "the two-term Prony fit did not converge; tau1_s and tau2_s are its last values"),
    Rule("prony-ramp-long", "note", r"^the ramp \(.*\) is not short against tau1",
         "the ramp is not short against tau1; g1, g2 corrected for it"),
    Rule("prony-tau2-long", "note", r"^tau2 \(.*\) is longer than the hold",
         "tau2 longer than the hold: poorly determined"),
    Rule("relaxation-no-time", "problem", r"^relaxation record without a time column",
         "relaxation records without a time column: no Prony fit", "export the time channel"),
    Rule("relaxation-hold-short", "problem", r"^relaxation hold of \d+ samples",
         "relaxation hold too short or time not increasing: no Prony fit"),
    Rule("unloading-missing", "info", r"ends at its last top without unloading",
         "the record ends without unloading: the last cycle's unloading energy is 0"),
    Rule("fit-worse-than-mean", "problem", r"^fit: R² .* < 0 on this curve",
         "the fit is worse than the curve's mean force (R² < 0)",
         "look at the QA figure; exclude the curve or check its units"),
    Rule("too-few-points", "problem", r"^only \d+ data points",
         "too few data points"),
    Rule("excluded", "info", r"^excluded: ", "excluded from statistics and fits"),
    Rule("could-not-analyse", "problem", r"^could not be analysed: ",
         "could not be analysed (excluded)"),
    Rule("could-not-read", "problem", r"^could not be read", "could not be read (excluded)"),
    Rule("blocks", "note", r"data blocks of comparable size|read block \d+",
         "the file holds several data blocks; the longest read"),
    Rule("kept-going", "info", r"^left out \d+ excluded", "excluded specimens left out"),
)


def _split(rule: Rule | None, text: str) -> tuple[str, str]:
    """The message and the fix of a sentence (its own fix when it carries one)."""
    if rule is not None and rule.split:
        m = re.search(rule.split, text)
        if m:
            own = text[m.start():].lstrip(":; ").strip()
            msg = text[:m.start()].rstrip(" :;")
            return msg, rule.fix or own
    return text, rule.fix if rule is not None else ""


def _kind_of(text: str) -> str:
    """A kind for a sentence no rule knows: its first words, lower case, numbers dropped."""
    words = re.findall(r"[A-Za-z]+", text.split(":")[0])[:4]
    return "-".join(w.lower() for w in words) or "other"


def rule_of(text: str) -> Rule | None:
    """The rule of :data:`RULES` a sentence matches first (None: no rule knows it)."""
    return next((r for r in RULES if r.regex.search(text)), None)


def classify(text: str, specimens: Iterable[str] = ()) -> Finding:
    """A sentence of a run as a :class:`Finding` (kind, severity and fix from :data:`RULES`;
    an unknown sentence is a ``problem`` of its own kind)."""
    rule = rule_of(text)
    msg, fix = _split(rule, text)
    if rule is None:
        return Finding(_kind_of(text), "problem", tuple(specimens), msg, fix)
    return Finding(rule.kind, rule.severity, tuple(specimens), msg, fix)


def merged(findings: Iterable[Finding], order: Sequence[str] = ()) -> list[Finding]:
    """Findings with the same kind, message and fix merged into one (their specimens
    together, in ``order``: the study's), severity first, then first appearance."""
    rank = {s: i for i, s in enumerate(order)}
    out: dict[tuple[str, str, str, str], list[str]] = {}
    for f in findings:
        key = (f.severity, f.kind, f.message, f.fix)
        have = out.setdefault(key, [])
        have.extend(s for s in f.specimens if s not in have)
    rows = [Finding(k, sev, tuple(sorted(sp, key=lambda s: rank.get(s, len(rank)))), m, fx)
            for (sev, k, m, fx), sp in out.items()]
    return sorted(rows, key=lambda f: SEVERITIES.index(f.severity)
                  if f.severity in SEVERITIES else len(SEVERITIES))


def _stem(sid: str) -> str:
    """A specimen id without its trailing number ('RH' of 'RH12')."""
    return re.sub(r"\d+$", "", sid)


def specimen_ranges(ids: Sequence[str], order: Sequence[str]) -> str:
    """Specimens as short text: runs of three or more that are consecutive in the study's
    ``order`` and share their id's stem as ``first–last`` ("C0–C9", "S1, S4–S6"; not
    "RH0–LU1" across two series)."""
    pos = {s: i for i, s in enumerate(order)}
    known = sorted((s for s in ids if s in pos), key=pos.__getitem__)
    parts: list[str] = []
    run: list[str] = []
    for s in known:
        if run and (pos[s] != pos[run[-1]] + 1 or _stem(s) != _stem(run[0])):
            parts.append(_run_text(run))
            run = []
        run.append(s)
    if run:
        parts.append(_run_text(run))
    parts.extend(s for s in ids if s not in pos)
    return ", ".join(parts)


def _run_text(run: Sequence[str]) -> str:
    return f"{run[0]}–{run[-1]}" if len(run) >= 3 else ", ".join(run)


@dataclass(frozen=True)
class Group:
    """The findings of one kind, as the Checks box and the terminal show them.

    Attributes
    ----------
    kind, severity : str
        As in :class:`Finding`.
    specimens : tuple of str
        Every specimen of the kind's findings, in the study's order.
    text : str
        The one line: the specimens, what was noticed and the fix.
    findings : tuple of Finding
        Each finding of the kind (``--verbose`` and the report's detail list them).
    """

    kind: str
    severity: str
    specimens: tuple[str, ...]
    text: str
    findings: tuple[Finding, ...]


def grouped(findings: Sequence[Finding], order: Sequence[str] = ()) -> list[Group]:
    """One :class:`Group` per kind: problems first, then notes, then info; within a
    severity in order of first appearance.  The line says the kind's one message when all
    its findings say the same (their specimens together), else the kind's title."""
    kinds: dict[tuple[str, str], list[Finding]] = {}
    for f in merged(findings, order):
        kinds.setdefault((f.severity, f.kind), []).append(f)
    out = []
    for (sev, kind), fs in kinds.items():
        specimens: list[str] = []
        for f in fs:
            specimens.extend(s for s in f.specimens if s not in specimens)
        rule = next((r for r in RULES if r.kind == kind), None)
        if len(fs) == 1 or rule is None:
            body = fs[0].message if len(fs) == 1 else f"{fs[0].message} (and {len(fs) - 1} " \
                "more like it)"
            fix = fs[0].fix
        else:
            title = rule.title
            if callable(title):
                ms = [m for f in fs if (m := rule.regex.search(f.message))]
                body = title(ms)
            else:
                body = title
            fix = next((f.fix for f in fs if f.fix), "") if rule.fix else ""
        who = specimen_ranges(specimens, order) if specimens else ""
        text = (f"{who}: " if who else "") + body + (f" — {fix}" if fix else "")
        out.append(Group(kind, sev, tuple(specimens), text, tuple(fs)))
    return out


def counts_text(groups: Sequence[Group]) -> str:
    """``"2 problems, 1 note"``: the kinds by severity (empty when there are none)."""
    n = {s: sum(1 for g in groups if g.severity == s) for s in SEVERITIES}
    words = {"problem": "problem", "note": "note", "info": "info"}
    return ", ".join(f"{k} {words[s]}{'s' if k != 1 and s != 'info' else ''}"
                     for s, k in n.items() if k)


def display_path(path: str | os.PathLike[str], base: str | os.PathLike[str] | None) -> str:
    """A path as an output shows it: relative to the study's folder ``base``, '/'-separated;
    its file name alone where it lies outside that folder (or there is no ``base``)."""
    p = Path(path)
    if base is None or not str(base):
        return p.name
    try:
        root, full = Path(base).resolve(), p.resolve()
    except (OSError, RuntimeError):  # a symbolic link loop: the path as written
        root, full = Path(os.path.abspath(base)), Path(os.path.abspath(p))
    try:
        return full.relative_to(root).as_posix()
    except ValueError:
        return p.name


_ABSOLUTE = re.compile(r"(?<![\w.~/-])(?:/|[A-Za-z]:[\\/])[^\s'\"(),;:<>|]*[^\s'\"(),;:<>|.]")


def relative_text(text: str, base: str | os.PathLike[str] | None) -> str:
    """``text`` with each absolute path in it shown by :func:`display_path` (a report is
    shared with co-authors: it must not carry the folders of the user's machine)."""
    def sub(m: re.Match[str]) -> str:
        s = m.group(0)
        if len(s) < 2 or "/" not in s.replace("\\", "/")[1:] and not Path(s).suffix:
            return s  # "/" alone or a unit like "/s": no path
        return display_path(s, base)
    return _ABSOLUTE.sub(sub, text)


def relative_finding(f: Finding, base: str | os.PathLike[str] | None) -> Finding:
    """A finding with the absolute paths in its message and fix made relative."""
    return replace(f, message=relative_text(f.message, base), fix=relative_text(f.fix, base))


def relative_record(value: Any, base: str | os.PathLike[str] | None) -> Any:
    """A JSON-like record (mappings, lists, texts) with every text that is an absolute path
    shown by :func:`display_path` (``ligfit-outputs.json``'s settings)."""
    if isinstance(value, dict):
        return {k: relative_record(v, base) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [relative_record(v, base) for v in value]
    if isinstance(value, str) and os.path.isabs(value):
        return display_path(value, base)
    return value
