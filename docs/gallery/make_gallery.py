"""Draw every figure kind ligfit makes, from the bundled SYNTHETIC demo study.

Run by the documentation build (``docs/conf.py``): it writes ``gallery/images/*.png`` and
``_generated/gallery.md``, the page ``gallery/index.md`` includes.  Every figure is drawn by
the same functions ``ligfit analyze`` and ``ligfit validate`` use, so the gallery is what a
user gets.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from ligfit import fit, load_study, pipeline
from ligfit.datasets import demo_study_path
from ligfit.output.figures import SUMMARY_REGISTRY
from ligfit.output.figures.specimen import specimen_figures
from ligfit.output.validation import validation_files
from ligfit.predict import validate_study

HERE = Path(__file__).resolve().parent
IMAGES = HERE / "images"
PAGE = HERE.parent / "_generated" / "gallery.md"

#: figure kind -> caption; the summary figures come from the registry (their alt text)
EXTRA = {
    "specimen": "The QA figure of one specimen (``figures/specimens/S1.png``): the curve, "
                "the load-bearing zero, the linear region, yield, failure and the fitted "
                "model along the specimen's own history.",
    "validation": "``ligfit validate`` (``figures/validation.png``): a fit to the 0.003 and "
                  "0.3 1/s specimens predicting the 0.03 1/s specimens it has not seen.",
}


def draw() -> dict[str, str]:
    """Write the images; return figure kind -> caption, in the order of the page."""
    IMAGES.mkdir(parents=True, exist_ok=True)
    study = load_study(demo_study_path())
    o = pipeline.run(study)
    captions: dict[str, str] = {}
    for entry in SUMMARY_REGISTRY:
        files = entry.draw(o, ["png"])
        if f"{entry.name}.png" in files:
            (IMAGES / f"{entry.name}.png").write_bytes(files[f"{entry.name}.png"])
            captions[entry.name] = f"``figures/{entry.name}.png``: {entry.alt}"
    first = replace(o.study, specimens=o.study.specimens[:1])
    qa = specimen_figures(first, o.analyses[:1], o.fit)
    (IMAGES / "specimen.png").write_bytes(next(iter(qa.values())))
    captions["specimen"] = EXTRA["specimen"]
    held = [s for s in study.specimens if s.strain_rate_per_s == 0.03]
    rest = [s for s in study.specimens if s.strain_rate_per_s != 0.03]
    res = fit(replace(study, specimens=tuple(rest)))
    val = validate_study(res, replace(study, specimens=tuple(held)))
    files = validation_files(val, res.model.name, synthetic=True)
    (IMAGES / "validation.png").write_bytes(files["figures/validation.png"])
    captions["validation"] = EXTRA["validation"]
    return captions


def main() -> None:
    captions = draw()
    lines = []
    for kind, caption in captions.items():
        lines += [f"## {kind}", "", f"```{{figure}} /gallery/images/{kind}.png", ":width: 100%",
                  "", caption, "```", ""]
    PAGE.parent.mkdir(exist_ok=True)
    PAGE.write_text("\n".join(lines), encoding="utf-8")


if __name__ == "__main__":
    main()
