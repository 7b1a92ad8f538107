"""One-off move of the README's user-guide sections into docs/ pages (issue 40).

Kept in the tree so the move can be checked: run it on the README of before the move
(``git show <commit>:README.md``) and compare with the pages.  Each ``## `` section of
the long README goes to one page; ``### `` sections named in SUBSECTIONS become ``## ``
sections of their page; the **Planning a study.** paragraph goes to the planning page.
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parents[1]

#: README section -> page (relative to docs/)
SECTIONS = {
    "Set-up": "getting-started.md",
    "The demo study is SYNTHETIC": "getting-started.md",
    "Worked example": "getting-started.md",
    "Bring your own data": "getting-started.md",
    "See and correct every specimen": "guide/reading.md",
    "Exports ligfit reads": "guide/reading.md",
    "What is computed": "guide/properties.md",
    "Robustness of the per-curve points": "guide/properties.md",
    "Statistics conventions (SPSS, as the reference study)": "guide/statistics.md",
    "The model and the fit": "guide/models-fitting.md",
    "Fitting": "guide/models-fitting.md",
    "Beyond the paper: validation, population bands, multi-ramp and relaxation tests":
        "guide/prediction-validation.md",
    "OpenSim": "guide/opensim.md",
    "Literature context": "about/literature.md",
    "Outputs of `analyze` / `demo`": "guide/outputs.md",
    "Every core, or a cluster": "guide/parallel.md",
    "Speed": "about/speed.md",
    "Citing": "about/citing.md",
    "Licence and data": "about/citing.md",
}
SUBSECTIONS = {"See and correct every specimen", "Exports ligfit reads"}
PLANNING = "**Planning a study.**"

#: README link target -> link target from a page one folder down (guide/, about/)
LINKS = {
    "docs/demo_fit.png": "../demo_fit.png",
    "docs/demo_properties.png": "../demo_properties.png",
    "src/ligfit/docs/model.md": "/guide/models-fitting.md",
    "src/ligfit/docs/statistics.md": "/guide/statistics.md",
    "src/ligfit/docs/file-formats.md": "/guide/file-formats.md",
    "#every-core-or-a-cluster": "/guide/parallel.md#every-core-or-a-cluster",
}


def split(readme: str) -> dict[str, list[str]]:
    """Page -> its moved Markdown blocks, in README order."""
    pages: dict[str, list[str]] = {}
    parts = re.split(r"^(#{2,3}) (.+)$", readme, flags=re.M)
    # parts: [preamble, hashes, title, body, hashes, title, body, ...]
    current = None
    for i in range(1, len(parts), 3):
        hashes, title, body = parts[i], parts[i + 1].strip(), parts[i + 2]
        if hashes == "##" or title in SUBSECTIONS:
            current = SECTIONS.get(title)
            if current is None:
                raise SystemExit(f"README section {title!r} has no page: add it to SECTIONS")
        text = f"## {title}\n{body}" if hashes == "##" or title in SUBSECTIONS else \
            f"### {title}\n{body}"
        for old, new in LINKS.items():
            target = new if "/" in current else new.replace("../", "")
            text = text.replace(f"]({old})", f"]({target})")
        text = text.replace("[benchmarks/HISTORY.md](benchmarks/HISTORY.md)",
                            "`benchmarks/HISTORY.md` (in the repository)")
        text = text.replace("```csv\n", "```text\n")  # Pygments has no CSV lexer
        if current == "guide/prediction-validation.md" and PLANNING in text:
            head, _, tail = text.partition(PLANNING)
            plan, sep, rest = tail.partition("\n\n**")
            pages.setdefault("guide/planning.md", []).append("## Planning a study\n\n"
                                                             + PLANNING + plan + "\n")
            text = head + (sep.lstrip("\n") + rest if sep else "")
        pages.setdefault(current, []).append(text.rstrip() + "\n")
    return pages


#: page -> (title and introduction, what follows the moved sections)
FRAME = {
    "getting-started.md": (
        "# Getting started\n\nInstall, run the bundled demo, then your own data: a sheet of "
        "specimens and the exports of your testing machine. The "
        "[tutorial](tutorials/tutorial.ipynb) "
        "does the same from Python, in a notebook.\n", ""),
    "guide/reading.md": (
        "# Reading exports\n\nThe sheet and the manifest are on the "
        "[getting-started page](../getting-started.md); every input and output file, field "
        "by field, is in [File formats](file-formats.md). This page: how each specimen is "
        "shown and corrected, and which testing-machine exports ligfit reads.\n", ""),
    "guide/properties.md": (
        "# Properties and protocols\n\nWhat ligfit measures on each curve, how the points "
        "are picked, and how a record's protocol decides which properties it has.\n",
        "\n## The installed guide: properties\n\n```{include} ../../src/ligfit/docs/model.md\n"
        ":heading-offset: 1\n:start-after: <!-- properties -->\n"
        ":end-before: <!-- /properties -->\n```\n"),
    "guide/statistics.md": (
        "# Statistics\n\nGroup statistics as the reference study reported them (SPSS), "
        "repeated measures, and the intervals of a fit over several specimens.\n",
        "\n```{include} ../../src/ligfit/docs/statistics.md\n:heading-offset: 1\n```\n"),
    "guide/models-fitting.md": (
        "# Models and fitting\n\nThe constitutive laws, the global fit, its uncertainty and "
        "identifiability, and the population fit.\n",
        "\n## The installed guide: models and fitting\n\n"
        "```{include} ../../src/ligfit/docs/model.md\n"
        ":heading-offset: 1\n:start-after: <!-- /properties -->\n```\n"),
    "guide/prediction-validation.md": (
        "# Prediction and validation\n\nWhat a fit predicts at rates and histories nobody "
        "tested, how it is validated on specimens it has not seen, population bands, and the "
        "records beyond one ramp to failure.\n", ""),
    "guide/planning.md": (
        "# Planning a study\n\nHow many specimens per rate a study needs to detect the "
        "rate effect a population fit predicts.\n", ""),
    "guide/opensim.md": ("# OpenSim export\n", ""),
    "guide/outputs.md": (
        "# Outputs\n\nWhat `ligfit analyze` and `ligfit demo` write; every column of every "
        "file is in [File formats](file-formats.md).\n", ""),
    "guide/parallel.md": (
        "# Every core, or a cluster\n\nHow many processes compute, on one machine or on a "
        "Dask cluster, and what stays the same whatever their number.\n", ""),
    "about/literature.md": ("# Literature context\n", ""),
    "about/speed.md": ("# Speed\n\nMeasured timings and what they cost; the design "
                       "history of each change stays in `benchmarks/HISTORY.md`.\n", ""),
    "about/citing.md": ("# Citing and licence\n\nThe machine-readable citation is "
                        "`CITATION.cff` at the top of the repository.\n", ""),
}


def main(readme_path: str) -> None:
    pages = split(Path(readme_path).read_text(encoding="utf-8"))
    for page, blocks in pages.items():
        head, tail = FRAME[page]
        out = DOCS / page
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(head + "\n" + "\n".join(blocks) + tail, encoding="utf-8")
        print(page, sum(b.count("\n") for b in blocks), "lines")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else str(DOCS.parent / "README.md"))
