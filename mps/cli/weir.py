"""Views of the weir scene: the paper's Figure 3 (hydrographs) and Figure 2 (snapshots)."""
from __future__ import annotations

from mps.cli.views import Views
from mps.cli.write import png

#: the instants of the paper's Figure 2 [s]
FIG2_TIMES = (1.10, 1.30, 1.50, 1.70, 1.90, 2.10, 2.30)


def add_arguments(p):
    from mps.cli.sweep import add_ensemble_flags
    p.add_argument("--animate", action="store_true", help="also write animation.gif")
    add_ensemble_flags(p)


def check(scene, t_end, args):
    """``--ensemble`` and what it cannot combine with are refused before the run; the
    ensemble's values (and a scheduler that does not answer) even without it."""
    from mps.cli.checks import check_ensemble_values
    check_ensemble_values(args)
    if getattr(args, "ensemble", None) is not None:
        from mps.cli.sweep import check_ensemble_args
        check_ensemble_args(args)


def ensemble_block(result, scene, args):
    """``summary["ensemble"]`` for ``--ensemble K``: the members are the registry's weir
    scene with the command's own options and parameters (member 0 is this very run,
    unperturbed); their smoothed hydrographs go into ``result.extra`` (``ensemble_q``,
    members x sections x windows) for the band in hydrograph.png and for later readers."""
    import numpy as np
    from mps.cli import flags
    from mps.cli.sweep import ensemble_summary
    from mps.scenes.registry import get
    t_end = float(result.meta["t_end"]) if "t_end" in result.meta else \
        float(result.meta["t_reached"])
    run = flags.spec_of(get("weir"), args, t_end=t_end)
    out = ensemble_summary(args, run)
    recs = out.pop("records", [])
    ok = [r for r in recs if r.get("status") == "ok" and r.get("hydrograph")]
    if ok and len({len(r["hydrograph"]["t"]) for r in ok}) == 1:
        result.extra["ensemble_q"] = np.array([r["hydrograph"]["q"] for r in ok])
        result.extra["ensemble_t"] = np.array(ok[0]["hydrograph"]["t"])
    return out


def summary(result, scene, args):
    from mps.driver.hydrograph import forms_block, peaks, surge_peaks
    s = {"info": result.meta["info"]}
    if getattr(args, "ensemble", None) is not None:
        s["ensemble"] = ensemble_block(result, scene, args)
    if result.extra and len(result.extra.get("q_t", ())):
        pk = peaks(result.extra)
        s.update(pk["smooth"])
        s["raw"] = pk["raw"]
        s["velocity_form"] = peaks(result.extra, form="velocity")["smooth"]
        s.update(forms_block(result.extra))     # every form, labelled (issue 28)
        s["volume_crossed_m2"] = {str(x): float(c.sum() * scene.l0 ** 2) for x, c in
                                  zip(result.extra["q_sections"],
                                      result.extra["q_crossings"])}
    if "releases" in scene.info:
        from mps.scenes.weir import pond_fill
        from mps.output.plotting import nearest_frames
        rel = result.meta["releases"]
        starts = [0.0] + [r["t_released"] for r in rel]
        s["releases"] = rel
        s["surges"] = surge_peaks(result.extra, starts)
        s["pond_fill_at_release"] = [
            pond_fill(result, nearest_frames(result, [t - 0.05])[0]) for t in starts[1:]]
    return s


def hydrograph_figure(result):
    from mps.output import plotting
    return plotting.plot_hydrograph(result).figure


def snapshots_figure(result):
    from mps.output import plotting
    return plotting.plot_snapshots(result, FIG2_TIMES)


def animation(result, path):
    from mps.output import plotting
    plotting.animate(result, path)


def figures(args):
    out = [("hydrograph.png", png(hydrograph_figure)),
           ("snapshots.png", png(snapshots_figure))]
    if args.animate:
        out.append(("animation.gif", animation))
    return out


WEIR = Views(summary=summary, figures=figures, add_arguments=add_arguments, check=check)
