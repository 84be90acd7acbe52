"""The verified discrete controller for export: estimator coefficients, gains, timing.

A digital controller is exported only when its sampled-data verdict
(:func:`synth.analysis.digital.verify_digital`) is ``verified``: either the result file carries
one (``synth optimize --sample-rate``, ``synth verify --sample-rate --json``) or
``synth export --sample-rate`` verifies the result's gains at that rate first. A result
verified only in continuous time gets its gain table, never a controller.
"""

from __future__ import annotations

from ..core.errors import InputError


def controller_from_verdict(digital: dict) -> dict:
    """The exported controller of a verified digital verdict (its ``to_dict()``)."""
    from ..core.model import DesignModel
    from ..core.sampling import sampled_design, velocity_estimator

    s = digital["sampled_design"]
    sampled = sampled_design(s["sample_rate_hz"], s["compute_delay_samples"], s["velocity"],
                             DesignModel(s["delay_s"], s["filter_cutoff_rad_s"]))
    estimator = velocity_estimator(sampled)
    if len(estimator.b) != 2 or len(estimator.a) > 2:  # the C step is first order
        raise InputError(f"velocity estimator {sampled.velocity!r} is not first order: the "
                         "exported C controller cannot run it")
    a1 = estimator.a[1] if len(estimator.a) > 1 else 0.0
    return {"sample_rate_hz": sampled.sample_rate_hz,
            "sample_period_s": sampled.sample_period_s,
            "compute_delay_samples": sampled.compute_delay_samples,
            "transport_delay_s": sampled.delay_s, "velocity": sampled.velocity,
            "filter_cutoff_rad_s": sampled.filter_cutoff_rad_s,
            "equivalent_delay_s": sampled.equivalent_delay_s,
            "estimator_b0": estimator.b[0], "estimator_b1": estimator.b[1],
            "estimator_a1": a1, "digitally_verified": True}


def verified_controllers(results: list[dict], label: str, sampled_for=None) -> list[dict | None]:
    """One controller (or None: continuous only) per result with gains.

    ``sampled_for(problem)`` gives the :class:`~synth.analysis.digital.SampledDesign` to verify a
    result at (``synth export --sample-rate``); without it the stored digital verdicts
    are used. Raises :class:`InputError` (nothing is exported) when a digital verdict
    is not ``verified``.
    """
    from ..analysis.digital import verify_digital
    from ..core.problem import problem_from_result

    controllers = []
    for index, result in enumerate(results):
        where = f"{label}" + (f" design {index}" if len(results) > 1 else "")
        if sampled_for is not None:
            problem = problem_from_result(result, label)
            sampled = sampled_for(problem)
            verdict = verify_digital(problem.plant, problem.gains, sampled,
                                     problem.requirements)
            if not verdict.verified:
                failed = "; ".join(f"{c.name}: {c.measured}" for c in verdict.failed())
                raise InputError(f"{where}: not {verdict.status.replace('not ', '')} at "
                                 f"{sampled.sample_rate_hz:g} Hz ({failed}); no digital "
                                 "controller exported")
            result["digital"] = verdict.to_dict()
        digital = result.get("digital")
        if digital is None:
            controllers.append(None)
        elif not digital.get("verified"):
            raise InputError(f"{where}: its digital verdict is {digital.get('status')}; "
                             "re-export with --sample-rate at a rate where it verifies")
        else:
            controllers.append(controller_from_verdict(digital))
    return controllers


CONTROLLER_FIELDS = ("sample_rate_hz", "sample_period_s", "compute_delay_samples",
                     "transport_delay_s", "equivalent_delay_s", "K1", "B1", "K2", "B2",
                     "estimator_b0", "estimator_b1", "estimator_a1")


def c_controller(rows: list[dict], c_double) -> list[str]:
    """C99 lines: the verified discrete controllers and their step function."""
    lines = [
        "/* Verified discrete controller (synth verify_digital): sample th_m, th_s at",
        " * t = k Ts, then the same velocity estimator on both,",
        " *   v[k] = b0 th[k] + b1 th[k-1] - a1 v[k-1],",
        " *   u[k] = -(K1 th_m[k] + B1 v_m[k]) + K2 th_s[k] + B2 v_s[k]   [Nm],",
        " * held (ZOH) from t = k Ts + compute_delay_samples Ts + transport_delay_s. The",
        " * verdict holds only for this rate, delay and estimator. */",
        "typedef struct {", *[f"    double {f};" for f in CONTROLLER_FIELDS],
        "    const char *velocity;", "} synth_controller_t;", "",
        "typedef struct { double th_m_prev, th_s_prev, v_m_prev, v_s_prev; } "
        "synth_controller_state_t;", "",
        "static const synth_controller_t synth_controllers[SYNTH_DESIGN_COUNT] = {",
    ]
    for row in rows:
        c = row["digital_controller"]
        gains = {"K1": row["K1_nm_per_rad"], "B1": row["B1_nm_s_per_rad"],
                 "K2": row["K2_nm_per_rad"], "B2": row["B2_nm_s_per_rad"]}
        values = ", ".join(c_double(gains[f] if f in gains else c[f]) for f in CONTROLLER_FIELDS)
        lines.append(f"    {{{values}, \"{c['velocity']}\"}},")
    lines += ["};", "",
              "/* Start (or restart) the estimator from the current encoder readings th_m, th_s",
              " * [rad]: the first synth_controller_step() at these readings then estimates zero",
              " * velocity (every estimator here has b0 + b1 = 0) instead of the kick",
              " * b0 * th that a zeroed state gives when the joint is not at 0 rad. */",
              "static inline void synth_controller_init(const synth_controller_t *c,",
              "                                         synth_controller_state_t *s,",
              "                                         double th_m, double th_s)",
              "{",
              "    (void)c;",
              "    s->th_m_prev = th_m; s->th_s_prev = th_s; s->v_m_prev = 0.0; s->v_s_prev = 0.0;",
              "}", "",
              "/* One controller period: the motor torque u[k] [Nm] from th_m[k], th_s[k] [rad].",
              " * Start from synth_controller_init() at the first readings. */",
              "static inline double synth_controller_step(const synth_controller_t *c,",
              "                                           synth_controller_state_t *s,",
              "                                           double th_m, double th_s)",
              "{",
              "    double v_m = c->estimator_b0 * th_m + c->estimator_b1 * s->th_m_prev"
              " - c->estimator_a1 * s->v_m_prev;",
              "    double v_s = c->estimator_b0 * th_s + c->estimator_b1 * s->th_s_prev"
              " - c->estimator_a1 * s->v_s_prev;",
              "    s->th_m_prev = th_m; s->th_s_prev = th_s; s->v_m_prev = v_m;"
              " s->v_s_prev = v_s;",
              "    return -(c->K1 * th_m + c->B1 * v_m) + c->K2 * th_s + c->B2 * v_s;",
              "}", "",
              "static inline const synth_controller_t *synth_controller(int index)",
              "{", "    return (index >= 0 && index < SYNTH_DESIGN_COUNT) ? "
              "&synth_controllers[index] : 0;", "}", ""]
    return lines + c_output_buffer(rows)


def c_output_buffer(rows: list[dict]) -> list[str]:
    """C99 lines: the torque buffer that realises the verified computation delay's whole
    samples ``n = floor(d)``, for firmware that writes the torque at the start of each
    period (before sampling); none when every design has ``d < 1`` (its torque is written
    as soon as it is computed). The fractional part of ``d`` is the time from the sampling
    instant to that write; only the firmware's timing provides it."""
    whole = [int(r["digital_controller"]["compute_delay_samples"]) for r in rows]
    if max(whole) < 1:
        return ["/* Computation delay below one sample: write u[k] as soon as it is computed",
                " * (d is then that latency in samples); no torque buffer is needed. */", ""]
    return [
        "/* The verified computation delay d, whole samples n = floor(d), for firmware that",
        " * writes the torque at the start of each period: per period k, first write",
        " * synth_torque_due(c, &b) = u[k - n] (0 until n periods have run), then sample,",
        " * compute u[k] = synth_controller_step(...) and call synth_torque_push(c, &b, u[k]).",
        " * The write at the period's start realises the n whole samples; a fractional part",
        " * d - n is the further time from the sampling instant to the write, which only the",
        " * firmware's timing can provide. A design with d < 1 writes u[k] as soon as it is",
        " * computed (there the two functions return 0 and do nothing). Zero the buffer at",
        " * start-up and when switching designs. */",
        f"#define SYNTH_MAX_WHOLE_DELAY {max(whole)}",
        "typedef struct { double pending[SYNTH_MAX_WHOLE_DELAY]; int next; } "
        "synth_torque_buffer_t;", "",
        "static inline int synth_whole_delay(const synth_controller_t *c)",
        "{", "    int n = (int)c->compute_delay_samples;",
        "    return n < SYNTH_MAX_WHOLE_DELAY ? n : SYNTH_MAX_WHOLE_DELAY;", "}", "",
        "static inline double synth_torque_due(const synth_controller_t *c,",
        "                                      const synth_torque_buffer_t *b)",
        "{", "    int n = synth_whole_delay(c);",
        "    return n > 0 ? b->pending[b->next % n] : 0.0;", "}", "",
        "static inline void synth_torque_push(const synth_controller_t *c,",
        "                                     synth_torque_buffer_t *b, double u)",
        "{", "    int n = synth_whole_delay(c);", "    if (n < 1) return;",
        "    b->pending[b->next % n] = u;", "    b->next = (b->next % n + 1) % n;", "}", ""]


def c_feedforward(metadata: dict, rows: list[dict], c_double) -> list[str]:
    """C99 lines: eq. (7)'s feed-forward coefficients per design and the function that
    takes the desired trajectory's derivatives (:mod:`synth.outputs.trajectory`)."""
    from ..core.model import Gains, Plant
    from .trajectory import feedforward_coefficients

    p = metadata["plant"]
    plant = Plant(p["Jm_kg_m2"], p["Bm_nm_s_per_rad"], p["Ks_nm_per_rad"], p["Jj_kg_m2"])
    lines = [
        "/* Feed-forward of eq. (7) (paper Sec. II-C): for a desired joint angle th_d(t)",
        " * (four times differentiable) and the external torque tau_d(t) the load applies",
        " * at the joint (tau_j of eq. 1, twice differentiable), add",
        " *   u_ff = a0 th + a1 th' + a2 th'' + a3 th''' + a4 th''''",
        " *          - (b0 tau + b1 tau' + b2 tau'')   [Nm]",
        " * to the FSF torque of eq. (2) (the discrete controller's, when exported): the",
        " * nominal model then follows th_d exactly; with delay and sampling it tracks",
        " * with an error that synth simulate --scenario track reports. th_d[k], tau_d[k]:",
        " * the k-th time",
        " * derivatives at the sampling instant [rad/s^k, Nm/s^k]. Eq. (7) prints +b for",
        " * the torque the joint exerts on its environment (-tau_j). */",
        "typedef struct { double a[5]; double b[3]; } synth_feedforward_t;", "",
        "static const synth_feedforward_t synth_feedforwards[SYNTH_DESIGN_COUNT] = {",
    ]
    for row in rows:
        gains = Gains(row["K1_nm_per_rad"], row["B1_nm_s_per_rad"], row["K2_nm_per_rad"],
                      row["B2_nm_s_per_rad"])
        a, b = feedforward_coefficients(plant, gains)
        lines.append(f"    {{{{{', '.join(c_double(v) for v in a)}}}, "
                     f"{{{', '.join(c_double(v) for v in b)}}}}},")
    lines += ["};", "",
              "static inline double synth_feedforward(const synth_feedforward_t *f,",
              "                                       const double th_d[5], "
              "const double tau_d[3])",
              "{",
              "    return f->a[0] * th_d[0] + f->a[1] * th_d[1] + f->a[2] * th_d[2]",
              "           + f->a[3] * th_d[3] + f->a[4] * th_d[4]",
              "           - (f->b[0] * tau_d[0] + f->b[1] * tau_d[1] + f->b[2] * tau_d[2]);",
              "}", "",
              "static inline const synth_feedforward_t *synth_feedforward_of(int index)",
              "{", "    return (index >= 0 && index < SYNTH_DESIGN_COUNT) ? "
              "&synth_feedforwards[index] : 0;", "}", ""]
    return lines


SCHEDULE_TIMING_FIELDS = ("sample_rate_hz", "sample_period_s", "compute_delay_samples",
                          "transport_delay_s", "estimator_b0", "estimator_b1", "estimator_a1")


def _rate_words(controller: dict | None) -> str:
    if controller is None:
        return ", continuous"
    return (f", digital {controller['sample_rate_hz']:g} Hz, compute delay "
            f"{controller['compute_delay_samples']:g} sample(s), velocity "
            f"{controller['velocity']}")


def schedule_controller(summary: dict) -> dict | None:
    """A verified pose-scheduled joint's digital controller (its summary's
    ``sampled_design``: rate, delays, estimator coefficients, as
    :func:`controller_from_verdict` gives a plain digital result's), or None: continuous.
    The schedule's cells were verified for this controller (docs/theory.md §15)."""
    timing = summary.get("sampled_design")
    if not timing or not summary.get("verified"):
        return None
    return controller_from_verdict({"sampled_design": timing})


def c_schedule_header(metadata: dict, schedules: list[tuple[str, object, dict]], c_double,
                      one_line) -> str:
    """A C99 header of pose-scheduled gains (``synth robot``): per joint a const table
    (breakpoints of the scheduling parameter, one gain set each) and an interpolation
    function ``synth_<joint>_gains_at`` computing what
    :meth:`synth.core.schedule_table.ScheduleTable.gains_at` computes, in the same order of
    IEEE double operations (docs/theory.md §15). ``schedules`` holds ``(joint, table,
    summary)`` of verified joints; numbers are written with 17 significant digits
    (``repr``, :func:`synth.outputs.export.render_schedule`'s ``c_double``), so the C tables
    equal the Python ones bit for bit; comment text is made safe by ``one_line``. Each
    joint's ``timing`` holds the digital controller its cells were verified for
    (:func:`schedule_controller`: rate, delays, velocity estimator; ``sample_rate_hz = 0``
    for a joint verified in continuous time only)."""
    _c_double = c_double

    def safe(text) -> str:
        return one_line(str(text), ascii_only=True)

    lines = [
        "/* Pose-scheduled gains generated by " + safe(metadata["tool"]) + " (do not edit).",
        f" * robot: {safe(metadata['robot'])} (sha256 {safe(metadata['robot_sha256'])})",
        " * Units: SI; Jj in kg m^2, K in Nm/rad, B in Nm s/rad. Controller (paper eq. 2):",
        " *   tau_m = -(K1 + B1 s) th_m + (K2 + B2 s) th_s",
        " * Per joint, the gains are linear in the joint inertia Jj between breakpoints",
        " * x[i] <= Jj < x[i+1]: t = (Jj - x[i]) / (x[i+1] - x[i]),",
        " * G = (1 - t) G[i] + t G[i+1] (K1, B1, K2, B2 each; synth's ScheduleTable).",
        " * Verified (every Jj of the range with the interpolated gains, together with the",
        " * listed uncertainty) only for Jj in [x[0], x[n-1]]: outside, the end gains are",
        " * returned and the function returns 1 (0 inside, -1 for a NaN Jj).",
    ]
    import textwrap

    for joint, table, summary in schedules:
        text = safe(f"{joint}: Jj {table.low!r} to {table.high!r} kg m^2, "
                    f"{len(table.breakpoints) - 1} cell(s), psi {summary.get('psi_rad')} rad, "
                    f"phase margin {summary.get('phase_margin_deg')} deg, delay "
                    f"{summary.get('delay_s')} s, uncertainty "
                    f"{summary.get('uncertainty') or 'none'}"
                    + _rate_words(schedule_controller(summary)))
        lines += [f" * {line}" for line in textwrap.wrap(text, 92, subsequent_indent="    ",
                                                         break_on_hyphens=False)]
    lines += [
        " */",
        "#ifndef SYNTH_SCHEDULE_H", "#define SYNTH_SCHEDULE_H", "",
        f"#define SYNTH_JOINT_COUNT {len(schedules)}", "",
        "typedef struct { double K1, B1, K2, B2; } synth_gains_t;", "",
        "/* The digital controller a joint's schedule was verified for: sample th_m, th_s at",
        " * t = k Ts, v[k] = b0 th[k] + b1 th[k-1] - a1 v[k-1] on both, torque held (ZOH)",
        " * from k Ts + compute_delay_samples Ts + transport_delay_s. sample_rate_hz = 0:",
        " * verified in continuous time only (no discrete controller). */",
        "typedef struct {",
        *[f"    double {f};" for f in SCHEDULE_TIMING_FIELDS],
        "    const char *velocity;",
        "} synth_schedule_timing_t;", "",
        "typedef struct {",
        "    const char *joint;",
        "    int count;                  /* breakpoints, at least 2 */",
        "    const double *jj_kg_m2;     /* strictly increasing */",
        "    const synth_gains_t *gains; /* one set per breakpoint */",
        "    const synth_schedule_timing_t *timing;",
        "} synth_schedule_t;", "",
        "/* The gains at joint inertia jj [kg m^2] into *out; 0 inside the verified range,",
        " * 1 outside it (clamped to the end gains), -1 for a NaN jj (the low end's gains). */",
        "static inline int synth_schedule_gains_at(const synth_schedule_t *s, double jj,",
        "                                          synth_gains_t *out)",
        "{",
        "    const double *x = s->jj_kg_m2;",
        "    const synth_gains_t *a, *b;",
        "    int lo = 0, hi = s->count - 1;",
        "    double t;",
        "    if (jj != jj) { *out = s->gains[0]; return -1; }",
        "    if (jj <= x[0]) { *out = s->gains[0]; return jj < x[0] ? 1 : 0; }",
        "    if (jj >= x[hi]) { *out = s->gains[hi]; return jj > x[hi] ? 1 : 0; }",
        "    while (hi - lo > 1) {       /* x[lo] <= jj < x[hi] */",
        "        int mid = lo + (hi - lo) / 2;",
        "        if (x[mid] <= jj) lo = mid; else hi = mid;",
        "    }",
        "    t = (jj - x[lo]) / (x[lo + 1] - x[lo]);",
        "    a = &s->gains[lo]; b = &s->gains[lo + 1];",
        "    out->K1 = (1.0 - t) * a->K1 + t * b->K1;",
        "    out->B1 = (1.0 - t) * a->B1 + t * b->B1;",
        "    out->K2 = (1.0 - t) * a->K2 + t * b->K2;",
        "    out->B2 = (1.0 - t) * a->B2 + t * b->B2;",
        "    return 0;",
        "}", "",
    ]
    for joint, table, summary in schedules:
        count = len(table.breakpoints)
        controller = schedule_controller(summary) or {}
        timing = ", ".join(_c_double(float(controller.get(f, 0.0)))
                           for f in SCHEDULE_TIMING_FIELDS)
        lines += [
            f"/* {joint}: {count} breakpoints */",
            f"static const synth_schedule_timing_t synth_{joint}_timing = {{{timing}, "
            f"\"{controller.get('velocity', '')}\"}};",
            f"static const double synth_{joint}_jj_kg_m2[{count}] = {{"
            + ", ".join(_c_double(x) for x in table.breakpoints) + "};",
            f"static const synth_gains_t synth_{joint}_gains[{count}] = {{",
            *[f"    {{{', '.join(_c_double(getattr(g, k)) for k in ('K1', 'B1', 'K2', 'B2'))}}},"
              for g in table.gains],
            "};",
            f"static const synth_schedule_t synth_{joint}_schedule = {{",
            f"    \"{joint}\", {count}, synth_{joint}_jj_kg_m2, synth_{joint}_gains,",
            f"    &synth_{joint}_timing}};", "",
            f"static inline int synth_{joint}_gains_at(double jj_kg_m2, synth_gains_t *out)",
            "{", f"    return synth_schedule_gains_at(&synth_{joint}_schedule, jj_kg_m2, out);",
            "}", ""]
    lines += [
        "/* Every joint, in the robot file's order. */",
        "static const synth_schedule_t *const synth_schedules[SYNTH_JOINT_COUNT] = {",
        *[f"    &synth_{joint}_schedule," for joint, _, _ in schedules], "};", "",
        "static inline const synth_schedule_t *synth_schedule(int index)",
        "{", "    return (index >= 0 && index < SYNTH_JOINT_COUNT) ? synth_schedules[index] : 0;",
        "}", "", "#endif /* SYNTH_SCHEDULE_H */", ""]
    return "\n".join(lines)
