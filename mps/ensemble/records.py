"""Reading a member's stored spec, whichever way it was written.

A sweep's member file (`mps.sweep`) holds ``spec``: since the run spec, ``{"run": RunSpec
dict, "index", "tag"}``; before it, ``{"scene", "scene_kwargs", "params", "t_end", "seed",
"jitter", "index", "tag", ...}``.  Both name the same members (`MemberSpec.from_legacy`),
and the convergence ladder's committed records hold both kinds.  `member_spec` gives the
`MemberSpec` of either; `scene_options` the flat view the answer and the lessons group
members by: the scene's options and `Params` overrides in one dict (``l0``, ``pond``,
``adaptive_dt``, ``sections``, ``pond_level``, ...) plus ``index``.
"""
from __future__ import annotations


def member_spec(spec: dict, count: int = 1):
    """The `mps.ensemble.member.MemberSpec` of a stored ``spec`` of either kind."""
    from mps.ensemble.member import MemberSpec
    if not isinstance(spec, dict) or not ("run" in spec or "scene_kwargs" in spec):
        raise ValueError("spec: a member's stored spec must be a dict with 'run' (a run "
                         "spec) or 'scene' and 'scene_kwargs' (written before the run spec); "
                         f"got {type(spec).__name__} with keys "
                         f"{sorted(spec) if isinstance(spec, dict) else '-'}")
    if "run" in spec:
        return MemberSpec.from_dict(spec)
    return MemberSpec.from_legacy(spec, count=count)


def scene_options(spec: dict) -> dict:
    """{option or parameter: value, ..., "index": i} of a stored ``spec`` of either kind:
    the scene's options (``pond``, ``sections``, ``pond_level``) and its `Params`
    overrides (``l0``, ``adaptive_dt``), as the run spec holds them."""
    m = member_spec(spec)
    out = dict(m.run.params_dict)
    out.update(m.run.options_dict)
    out.setdefault("pond_level", None)
    out["index"] = m.index
    return out
