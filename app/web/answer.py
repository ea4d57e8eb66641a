"""The answer's statement for the explore bundle (build time, CPython): `mps.answer`'s one
sentence, rendered per bundle run, so the page (standard library, `page.answer_text`) only
looks it up.  The class scene's own run (10°, pond on) states its own ensemble as the class
result; every other run states the answer file's class row."""
from __future__ import annotations

from mps import answer

#: the class scene's slope [degrees] and pond (`mps.scenes.weir.class_scene`'s defaults)
CLASS_SLOPE, CLASS_POND = 10.0, True


def bundle_answer(runs) -> dict:
    """The header's ``answer`` block for ``runs`` [(info, blob), ...]: ``text`` (the
    sentence beside the answer file's class row, for live runs), ``robust`` (the pond
    effect at each l0), ``by_run`` (run key -> its sentence), ``source`` and the answer."""
    a = answer.load()
    by_run = {}
    for info, _ in runs:
        mine = (abs(float(info["slope_deg"]) - CLASS_SLOPE) < 1e-9
                and bool(info["pond"]) == CLASS_POND)
        by_run[info["key"]] = answer.sentence(a, info.get("ensemble") if mine else None)
    return {"text": answer.sentence(a), "robust": answer.robust(a), "by_run": by_run,
            "source": a["source"], "answer": a}
