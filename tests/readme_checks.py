"""The README's table of checks, rendered from the numbers the tests measure (``measured`` fixture).

Each row names the measured keys it shows; bounds are the measured maxima rounded up to two significant
digits (so the README's "<= X" is true and at most ~10 % above the measurement). ``scripts/readme_numbers.py``
runs the measuring tests and writes the table into the README; ``tests/test_zz_readme_numbers.py`` checks
the README against the numbers of the running session.
"""

from __future__ import annotations

import math

BEGIN, END = "<!-- checks:begin -->", "<!-- checks:end -->"
PLACEHOLDER = r"\{([#~]?\w+)\}"


def up(x: float) -> str:
    """x rounded up to two significant digits, e.g. 4.27e-11 -> '4.3e-11'; 0 -> '0'."""
    if x <= 0:
        return "0"
    e = math.floor(math.log10(x))
    m = math.ceil(round(x / 10**e * 10, 9)) / 10
    if m >= 10:
        m, e = m / 10, e + 1
    return f"{m:g}e{e}" if not -3 <= e <= 3 else f"{m * 10**e:.{max(0, 1 - e)}f}"


#: (what is checked, template with {key} placeholders, keys shown as bounds, keys shown as counts)
ROWS: list[tuple[str, str]] = [
    (
        "loop closure along the case study",
        "position ≤ {loop_position_m} m, velocity ≤ {loop_velocity_m_s} m/s, "
        "acceleration ≤ {loop_acceleration_m_s2} m/s²",
    ),
    ("dynamics residual of every sample outside the parallel bands", "≤ {dynamics_residual_N} N"),
    (
        "independent Newton-Euler formulation (numpy, no Pinocchio), both configurations",
        "≤ {newton_euler_N} N over {#newton_euler_samples} samples",
    ),
    ("removable singular instants vs the extrapolated limit", "≤ {removable_limit_N} N"),
    (
        "power balance (actuators + spring + external = dE/dt)",
        "≤ {power_balance_W} W; the printed eq. (17) breaks it by up to {~printed_eq17_W} W",
    ),
    (
        "inverse → `pin.constraintDynamics` round trip",
        "a to ≤ {round_trip_a_rel}, λ to ≤ {round_trip_lambda_rel} (relative)",
    ),
    ("the generic core on a UR5 closed into a loop", "a to ≤ {ur5_a_rel}, λ to ≤ {ur5_lambda_rel} (relative)"),
    (
        "the library's mechanisms vs independent formulations",
        "four-bar vs the textbook formula ≤ {fourbar_Nm} N m, five-bar vs Lagrange ≤ {fivebar_Nm} N m, "
        "Delta vs Newton-Euler body by body ≤ {delta_Nm} N m",
    ),
    ("yourdfpy vs Pinocchio forward kinematics of the URDF", "≤ {yourdfpy_fk}"),
]


def keys(template: str) -> list[str]:
    import re

    return [k.lstrip("#~") for k in re.findall(PLACEHOLDER, template)]


def render_row(label: str, template: str, values: dict[str, float]) -> str:
    import re

    def fill(m: re.Match[str]) -> str:
        k = m.group(1)
        if k.startswith("#"):
            return str(int(values[k[1:]]))
        if k.startswith("~"):
            return f"{values[k[1:]]:.3g}"
        return up(values[k])

    body = re.sub(PLACEHOLDER, fill, template)
    return f"| {label} | {body} |"


def render_table(values: dict[str, float]) -> str:
    lines = [BEGIN, "| check | measured |", "|---|---|"]
    lines += [render_row(label, t, values) for label, t in ROWS]
    lines += ["| every derivative vs finite differences | ω, ω̇, Q̇, Q̈, ṗ, p̈, J, v and a of all 13 joints |", END]
    return "\n".join(lines)


SHOCK_BEGIN, SHOCK_END = "<!-- shock:begin -->", "<!-- shock:end -->"
#: The shock table (README, forward simulation): rows of (label, switchable template, locked template), the
#: values shown to three significant digits ({~key}).
SHOCK_ROWS: list[tuple[str, str, str]] = [
    ("peak middle-leg force during the pulse", "{~shock_Fw_pulse_switchable} N", "{~shock_Fw_pulse_locked} N"),
    (
        "peak driving forces during the pulse",
        "{~shock_Fd1_pulse_switchable} / {~shock_Fd2_pulse_switchable} / {~shock_Fd3_pulse_switchable} N",
        "{~shock_Fd1_pulse_locked} / {~shock_Fd2_pulse_locked} / {~shock_Fd3_pulse_locked} N",
    ),
    (
        "peak spring energy, slide travel",
        "{~shock_spring_J_switchable} J, {~shock_travel_m_switchable} m",
        "{~shock_spring_J_locked} J, {~shock_travel_m_locked} m",
    ),
    ("peak driving force over the run", "{~shock_Fd_run_switchable} N", "{~shock_Fd_run_locked} N"),
]


def three(x: float) -> str:
    """Three significant digits, without an exponent for values up to 1e6."""
    return f"{x:.0f}" if abs(x) >= 1000 else f"{x:.3g}"


def render_shock(values: dict[str, float]) -> str:
    import re

    def fill(template: str) -> str:
        return re.sub(PLACEHOLDER, lambda m: three(values[m.group(1).lstrip("#~")]), template)

    lines = [SHOCK_BEGIN, "| | switchable | locked |", "|---|---|---|"]
    lines += [f"| {label} | {fill(a)} | {fill(b)} |" for label, a, b in SHOCK_ROWS]
    return "\n".join([*lines, SHOCK_END])
