"""The table ``flipper-rl eval`` prints: a summary of :mod:`flipper_rl.control.evaluation` for a reader, each
row saying what its figure means where a bare number would mislead (a margin that dips below 0 at every
pivot, seat figures at a physics step where they are not converged)."""

from __future__ import annotations

from flipper_rl.sim.comfort import CONVERGED_PHYSICS_DT_S


def format_table(summary: dict, title: str, physics_dt_s: float | None = None) -> str:
    """A human-readable table of a summary (rows the env gives no data for are left out).

    ``physics_dt_s``: the physics step the episodes ran at; above
    :data:`~flipper_rl.sim.comfort.CONVERGED_PHYSICS_DT_S` the seat's figures are marked as not converged.
    """
    rows = [
        ("episodes", summary["episodes"], "{}"),
        ("success rate", summary.get("success_rate"), "{:.2f}"),
        ("flip rate", summary.get("flip_rate"), "{:.2f}"),
        ("  roll-over rate (roll took it over)", summary.get("roll_over_rate"), "{:.2f}"),
        ("  pitch-over rate (pitch took it over)", summary.get("pitch_over_rate"), "{:.2f}"),
        ("physics failure rate (diverged, not flips)", summary.get("physics_failure_rate") or None, "{:.2f}"),
        ("guard took over / governor slowed (share of episodes)", summary.get("guard_rate"), "{:.2f}"),
        ("mean return", summary["mean_return"], "{:.1f}"),
        ("mean climbed fraction", summary.get("mean_climbed_fraction"), "{:.2f}"),
        ("mean time to goal (s)", summary.get("mean_time_to_goal_s"), "{:.2f}"),
        ("mean squared gyro (rad/s)^2", summary.get("mean_sq_gyro"), "{:.4f}"),
        ("largest tilt (deg; climbable flights slope <= 39)", summary.get("max_tilt_deg"), "{:.1f}"),
        ("min margin, instantaneous (deg; < 0 at pivots)", summary.get("min_stability_margin_deg"), "{:.1f}"),
        ("min margin held 1 s (deg)", summary.get("min_sustained_margin_deg"), "{:.1f}"),
    ]
    unconverged = physics_dt_s is not None and physics_dt_s > CONVERGED_PHYSICS_DT_S * (1 + 1e-9)
    mark = " *" if unconverged else ""
    # the accelerations' figures depend on the physics step; the seat's angle and its rate do not
    rows += [(name + mark, summary.get(key), fmt) for name, key, fmt in (
        ("seat comfort a_v, ISO 2631-1 (m/s^2)", "mean_comfort_av_mps2", "{:.3f}"),
        ("seat vertical VDV (m/s^1.75)", "mean_comfort_vdv_z_mps175", "{:.3f}"),
        ("largest crest factor", "max_comfort_crest_factor", "{:.1f}"),
        ("mean peak jerk (m/s^3)", "mean_peak_jerk_mps3", "{:.0f}"))]
    rows += [("largest seat pitch (deg)", summary.get("max_seat_pitch_deg"), "{:.1f}"),
             ("largest seat pitch rate (deg/s)", summary.get("max_seat_pitch_rate_deg_s"), "{:.0f}")]
    stairs = summary.get("mean_sq_gyro") is not None
    shown = [(k, "-" if v is None else fmt.format(v)) for k, v, fmt in rows
             if v is not None or (stairs and k.startswith("mean time"))]
    width = max(len(k) for k, _ in shown)
    lines = [title, "-" * (width + 12)]
    lines += [f"{k:<{width}}  {v:>9}" for k, v in shown]
    if unconverged and summary.get("mean_comfort_av_mps2") is not None:
        lines.append(f"* not converged at the {physics_dt_s * 1e3:g} ms physics step (a_v about twice its "
                     f"converged value); run at {CONVERGED_PHYSICS_DT_S * 1e3:g} ms for the passenger's figures "
                     "(docs/comfort.md)")
    return "\n".join(lines)
