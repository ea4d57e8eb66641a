"""The peak ratio of an ensemble under every hydrograph form (`mps.driver.hydrograph.FORMS`):
"smoothed" (the default), "raw 0.02 s" count, "raw 0.02 s" velocity, side by side."""
from __future__ import annotations

from mps.driver.hydrograph import DEFAULT_FORM, FORMS
from mps.ensemble.stats import describe, ok_members


def form_stats(members) -> dict:
    """{"form": the default form, "forms": {form: {label, ratio: describe(...),
    peak_q_in: ..., peak_q_weir: ...}}} over the finished members that hold ``forms``
    (members from before the forms were recorded have none: then {} )."""
    ok = [m for m in ok_members(members) if m.get("forms")]
    if not ok:
        return {}
    out = {}
    for form, (_, label, why) in FORMS.items():
        out[form] = dict(label=label, why=why,
                         **{k: describe([m["forms"][form][k] for m in ok])
                            for k in ("peak_ratio", "peak_q_in", "peak_q_weir")})
    return dict(form=DEFAULT_FORM, forms=out)
