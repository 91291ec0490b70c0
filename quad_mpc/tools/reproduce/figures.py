"""The paper's figures for our runs: Fig. 5 and 4 per run, Fig. 2 and 3 over the sweeps."""

from __future__ import annotations

from pathlib import Path

from quad_mpc import plots
from quad_mpc.analysis import AnalysisResult
from quad_mpc.tools.reproduce.cases import PAPER_FIG3

__all__ = ["run_figures", "sweep_figures"]


def run_figures(result: AnalysisResult, folder: Path, name: str, verdict: str) -> dict[str, str]:
    """Fig. 5 (3-D path, per-axis tracking and error) and Fig. 4 (inputs) of one run.

    Returns ``{figure key: file name relative to folder}``.
    """
    tag = "" if verdict == "ok" else f" [{verdict.upper()}]"
    out = {
        "fig5_3d": plots.plot_trajectory_3d(
            result.position, result.reference, folder / f"{name}_fig5_3d.png",
            title=f"Fig. 5 (ours): {name}{tag}, reference vs flown"),
        "fig5_tracking": plots.plot_tracking(
            result.t, result.position, result.reference, folder / f"{name}_fig5_tracking.png",
            title=f"Fig. 5 (ours): {name}{tag}, position vs reference and tracking error"),
    }
    if result.control_t.size >= 2:
        out["fig4_controls"] = plots.plot_controls(
            result.control_t, result.control_u, result.lower, result.upper,
            folder / f"{name}_fig4_controls.png",
            title=f"Fig. 4 (ours): {name}{tag}, control inputs (axes scaled to the signal)")
    return {k: Path(v).name for k, v in out.items()}


def _rows(results: list[dict], group: str) -> list[dict]:
    return [r for r in results if r["group"] == group and "tracking" in r]


def sweep_figures(results: list[dict], folder: Path, headline: str) -> dict[str, str]:
    """Fig. 2 (settling time and overshoot vs N) and Fig. 3 (nRMSE vs disturbance).

    ``headline`` is the tracking key of the headline normalization (e.g. ``nrmse_rms_pct``).
    Returns ``{figure key: file name relative to folder}``.
    """
    out: dict[str, str] = {}
    rows = _rows(results, "fig2")
    if len(rows) >= 2:
        n = [r["labels"]["N"] for r in rows]
        lost = [r["verdict"]["level"] == "lost" for r in rows]

        def col(key: str) -> dict[str, list]:
            return {ax: [((r.get("step") or {}).get(ax) or {}).get(key) for r in rows]
                    for ax in "xyz"}

        out["fig2"] = plots.plot_sweep(
            n, {"settling time (2 % band) [s]": col("settling_time"),
                "overshoot [%]": col("overshoot_pct")},
            folder / "fig2_step_vs_N.png", xlabel="prediction horizon N [steps]", lost=lost,
            title="Fig. 2 (ours): step to (3, 2, -5) m, settling time and overshoot vs N\n"
                  "(the paper's Figure 2 gives trends only: settling up, overshoot down with N)"
        ).name
    rows = _rows(results, "fig3")
    if len(rows) >= 2:
        d = [r["labels"]["disturbance"] for r in rows]
        lost = [r["verdict"]["level"] == "lost" for r in rows]
        series = {ax: [r["tracking"][ax][headline] for r in rows] for ax in "xyz"}
        out["fig3"] = plots.plot_sweep(
            d, series, folder / "fig3_rmse_vs_disturbance.png",
            xlabel="constant input disturbance d on u1..u4 [N, N, N, N m]",
            ylabel="normalized RMSE, RMSE / RMS(reference) [%]", lost=lost,
            reference_lines=dict(PAPER_FIG3),
            title="Fig. 3 (ours): step to (3, 2, -5) m, normalized RMSE vs disturbance\n"
                  "dashed: the paper's constant values").name
    return out

