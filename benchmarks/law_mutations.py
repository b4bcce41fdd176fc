"""Mutation check of the brain's laws (a benchmark, not a test): does each law's own test module
catch a change to any single term of its equation?

    .venv/bin/python benchmarks/law_mutations.py [--only LABEL_SUBSTRING] [--write]

For each mutation (file, exact source snippet, mutated snippet, law) the snippet is replaced in
the working tree, the law's test module runs (``pytest -q -x``, numba off and its caches
deleted so the mutated source is what runs), and the file is restored whatever happens. Prints
a table: law, mutation, the test that caught it or NOT CAUGHT; ``--write`` also saves it to
``benchmarks/law_mutations.md``. Exits 1 when a mutation is not caught.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
from pathlib import Path
from typing import NamedTuple

ROOT = Path(__file__).resolve().parents[1]
TABLE = ROOT / "benchmarks" / "law_mutations.md"

NAV, GEOMETRY = "src/netpen/brain/navigation.py", "src/netpen/dvl_geometry.py"
GUIDANCE, TASKS = "src/netpen/brain/guidance.py", "src/netpen/brain/tasks.py"
CONTROL, ALLOCATION = "src/netpen/brain/control.py", "src/netpen/brain/allocation.py"
TEST_MODULE = {  # each law's own test module
    NAV: "tests/brain/test_estimator.py",
    GEOMETRY: "tests/brain/test_estimator.py",
    GUIDANCE: "tests/brain/test_guidance.py",
    TASKS: "tests/brain/test_guidance.py",
    CONTROL: "tests/brain/test_control.py",
    ALLOCATION: "tests/brain/test_allocation.py",
}


class Mutation(NamedTuple):
    """One single-term change: ``original`` (exactly once in ``path``) becomes ``mutated``."""

    path: str
    original: str
    mutated: str
    law: str


DISTANCE = "return abs(x - b * y - c * z + d) / math.sqrt(1.0 + b**2 + c**2)"
NORTH = "north = R_nd[0, 0] - R_nd[0, 1] * b - R_nd[0, 2] * c"
EAST = "east = R_nd[1, 0] - R_nd[1, 1] * b - R_nd[1, 2] * c"
FIT_ROW = "points_d[j, 0], points_d[j, 1], points_d[j, 2], 1.0"
LOS_ANGLE = "los = math.atan(y_los / delta)"
LOS_PATH = "along, cross = p.speed_mps * math.cos(los), -p.speed_mps * math.sin(los)"
ROTATION = "a = -wrap_angle(psi_rad - psi_d_rad) - alpha_rad"
Y_INT = "y_int += dt_s * delta * y_e_m / (delta**2 + y_los**2)"
E_NORM = "e = math.sqrt(q_ye * y_e**2 + q_u * u_err**2 + q_v * v_err**2)"
PID_TAU = "tau = -law.kp * error - integral - law.kd * error_rate + law.inertia * ref_accel"
PID_INT = "integral += dt_s * (law.ki * error - shortfall / law.antiwindup_time_s)"
SMC_TAU = "tau = law.k_d * s + law.k_s * max(-1.0, min(1.0, s / law.phi)) + law.bias_n"
STA_TAU = "tau = -alpha * math.sqrt(abs(s)) * signum(s) + v"
STA_V = "v += dt_s * (-sta_beta(law, alpha) * signum(s) + shortfall / law.antiwindup_time_s)"
BETA = "return 2 * law.epsilon * alpha + law.lam + 4 * law.epsilon**2"
PRIMARY = "primary[i] = B_pinv[i, 0] * x + kappa * B_pinv[i, 1] * y + B_pinv[i, 3] * tau[3]"
COMMON = "horizontal[i] = B_pinv[i, 0] * x + B_pinv[i, 1] * y + B_pinv[i, 3] * tau[3]"
FAILED = (
    "B_h = self.B * healthy  # a failed thruster's column is gone\n"
    "        W_inv = np.diag(np.where(healthy, 1.0 / w, 0.0))"
)
COMMAND = "commands[i] = min(max(sign * math.sqrt(abs(f) / k), -1.0), 1.0)"

MUTATIONS = [
    # (6.1)-(6.11): the plane fit
    Mutation(NAV, DISTANCE, DISTANCE.replace("x - b * y", "x + b * y"), "(6.11) distance"),
    Mutation(NAV, DISTANCE, DISTANCE.replace("- c * z", "+ c * z"), "(6.11) distance"),
    Mutation(NAV, DISTANCE, DISTANCE.replace("c * z + d)", "c * z - d)"), "(6.11) distance"),
    Mutation(NAV, DISTANCE, DISTANCE.replace("(x - b", "(-b"), "(6.11) distance"),
    Mutation(NAV, DISTANCE, DISTANCE.replace(" + c**2)", ")"), "(6.11) distance"),
    Mutation(NAV, DISTANCE, DISTANCE.replace("1.0 + b**2", "b**2"), "(6.11) distance"),
    Mutation(NAV, DISTANCE, DISTANCE.replace("abs(", "("), "(6.11) distance"),
    Mutation(NAV, NORTH, NORTH.replace("- R_nd[0, 1] * b", "+ R_nd[0, 1] * b"), "(6.5)-(6.6) heading"),
    Mutation(NAV, NORTH, NORTH.replace("- R_nd[0, 2] * c", "+ R_nd[0, 2] * c"), "(6.5)-(6.6) heading"),
    Mutation(NAV, EAST, EAST.replace("- R_nd[1, 2] * c", "+ R_nd[1, 2] * c"), "(6.5)-(6.6) heading"),
    Mutation(NAV, "math.atan2(east, north)", "math.atan2(north, east)", "(6.5)-(6.6) heading"),
    Mutation(NAV, FIT_ROW, FIT_ROW.replace(", 1.0", ", 0.0"), "(6.2)-(6.3) least squares"),
    Mutation(
        NAV,
        FIT_ROW,
        FIT_ROW.replace("[j, 1], points_d[j, 2]", "[j, 2], points_d[j, 1]"),
        "(6.2)-(6.3) least squares",
    ),
    Mutation(GEOMETRY, "a = slant_range_m[j] * cos_gamma", "a = slant_range_m[j]", "(6.1) beam points"),
    # (7.1): psi_d and alpha
    Mutation(
        GUIDANCE,
        "return -math.pi / 2 if starboard else math.pi / 2",
        "return math.pi / 2 if starboard else -math.pi / 2",
        "(7.1) alpha",
    ),
    Mutation(
        GUIDANCE,
        "side_angle(params.direction) + self.yaw_bias_rad",
        "side_angle(params.direction) - self.yaw_bias_rad",
        "(7.1) alpha",
    ),
    Mutation(GUIDANCE, '(1.0 if params.direction == "starboard" else -1.0)', "(1.0)", "(7.1) alpha"),
    Mutation(
        TASKS,
        "psi_d = wrap_angle(normal + p.yaw_bias_rad)",
        "psi_d = wrap_angle(normal - p.yaw_bias_rad)",
        "(7.1) psi_d",
    ),
    # (7.11)-(7.12): the crosstrack
    Mutation(
        GUIDANCE,
        "return distance_m - desired_m if starboard else desired_m - distance_m",
        "return distance_m - desired_m",
        "(7.11) crosstrack",
    ),
    Mutation(
        GUIDANCE,
        "wrap_angle(psi_d_rad - psi_f_rad)",
        "wrap_angle(psi_f_rad - psi_d_rad)",
        "(7.12) feedforward",
    ),
    Mutation(GUIDANCE, "return term if starboard else -term", "return term", "(7.12) feedforward"),
    # (7.2): the crabbing LOS law
    Mutation(GUIDANCE, LOS_ANGLE, LOS_ANGLE.replace("/ delta", "/ (2 * delta)"), "(7.2) LOS"),
    Mutation(
        GUIDANCE, LOS_PATH, LOS_PATH.replace("-p.speed_mps * math.sin", "p.speed_mps * math.sin"), "(7.2) LOS"
    ),
    Mutation(
        GUIDANCE, LOS_PATH, LOS_PATH.replace("p.speed_mps * math.cos(los),", "math.cos(los),"), "(7.2) LOS"
    ),
    Mutation(GUIDANCE, ROTATION, ROTATION.replace("a = -wrap", "a = wrap"), "(7.2) LOS"),
    Mutation(GUIDANCE, ROTATION, ROTATION.replace("- alpha_rad", "+ alpha_rad"), "(7.2) LOS"),
    Mutation(
        GUIDANCE,
        "along_mps * math.cos(a) - cross_mps * math.sin(a)",
        "along_mps * math.cos(a) + cross_mps * math.sin(a)",
        "(7.2) LOS",
    ),
    Mutation(
        GUIDANCE,
        "along_mps * math.sin(a) + cross_mps * math.cos(a)",
        "along_mps * math.sin(a) - cross_mps * math.cos(a)",
        "(7.2) LOS",
    ),
    Mutation(GUIDANCE, "along *= speed_scale", "cross *= speed_scale", "(7.2) LOS"),
    # (7.10): relative velocities with integral action
    Mutation(GUIDANCE, Y_INT, Y_INT.replace("delta * y_e_m", "delta * y_los"), "(7.10) integral"),
    Mutation(GUIDANCE, Y_INT, Y_INT.replace("+ y_los**2", "+ y_e_m**2"), "(7.10) integral"),
    Mutation(GUIDANCE, Y_INT, Y_INT.replace("(delta**2", "(delta"), "(7.10) integral"),
    Mutation(GUIDANCE, Y_INT, Y_INT.replace("dt_s * delta", "delta"), "(7.10) integral"),
    Mutation(GUIDANCE, "y_los = y_e_m + p.sigma * y_int", "y_los = y_e_m + y_int", "(7.10) integral"),
    Mutation(GUIDANCE, LOS_ANGLE, LOS_ANGLE.replace("y_los /", "y_e_m /"), "(7.10) integral"),
    Mutation(GUIDANCE, "p.relative_velocity and p.sigma > 0", "p.sigma > 0", "(7.10) integral"),
    # (7.14): the speed supervisor, and the thrust governor
    Mutation(GUIDANCE, E_NORM, E_NORM.replace("q_ye * y_e**2", "y_e**2"), "(7.14) supervisor"),
    Mutation(GUIDANCE, E_NORM, E_NORM.replace("q_u * u_err", "q_v * u_err"), "(7.14) supervisor"),
    Mutation(GUIDANCE, E_NORM, E_NORM.replace("q_v * v_err", "q_u * v_err"), "(7.14) supervisor"),
    Mutation(GUIDANCE, E_NORM, E_NORM.replace("math.sqrt(", "("), "(7.14) supervisor"),
    Mutation(
        GUIDANCE, "return (e_max - e) / (e_max - e_tol)", "return (e_max - e) / e_max", "(7.14) supervisor"
    ),
    Mutation(
        GUIDANCE,
        "if e > e_max:\n        return 0.0",
        "if e > e_max:\n        return 0.1",
        "(7.14) supervisor",
    ),
    Mutation(
        GUIDANCE,
        "if e < e_tol:\n        return 1.0",
        "if e < e_tol:\n        return 0.9",
        "(7.14) supervisor",
    ),
    Mutation(
        GUIDANCE,
        "along, cross = gamma * along, gamma * cross",
        "along, cross = gamma * along, cross",
        "(7.14) supervisor",
    ),
    Mutation(GUIDANCE, "        along = gamma * along\n", "        along = along\n", "(7.14) supervisor"),
    Mutation(
        GUIDANCE,
        "dt_s * (1.0 - horizontal_scale) / p.slowdown_time_s",
        "dt_s * horizontal_scale / p.slowdown_time_s",
        "governor",
    ),
    Mutation(GUIDANCE, "scale += dt_s / p.recovery_time_s", "scale += dt_s * p.recovery_time_s", "governor"),
    # (8.1)-(8.3): PID
    Mutation(CONTROL, PID_TAU, PID_TAU.replace("-law.kp * error", "law.kp * error"), "(8.1)-(8.3) PID"),
    Mutation(CONTROL, PID_TAU, PID_TAU.replace("- integral", "+ integral"), "(8.1)-(8.3) PID"),
    Mutation(
        CONTROL, PID_TAU, PID_TAU.replace("- law.kd * error_rate", "+ law.kd * error_rate"), "(8.1)-(8.3) PID"
    ),
    Mutation(CONTROL, PID_TAU, PID_TAU.replace("law.inertia * ref_accel", "ref_accel"), "(8.1)-(8.3) PID"),
    Mutation(CONTROL, PID_INT, PID_INT.replace("law.ki * error", "error"), "(8.1)-(8.3) PID"),
    Mutation(CONTROL, PID_INT, PID_INT.replace("dt_s * (", "("), "(8.1)-(8.3) PID"),
    Mutation(
        CONTROL,
        PID_INT,
        PID_INT.replace("/ law.antiwindup_time_s", "* law.antiwindup_time_s"),
        "(8.1)-(8.3) PID anti-windup",
    ),
    # (8.4)-(8.9): SMC
    Mutation(
        CONTROL, "s = -law.lam * error - error_rate", "s = -law.lam * error + error_rate", "(8.4)/(8.6) SMC"
    ),
    Mutation(CONTROL, "s = -law.lam * error - error_rate", "s = -error - error_rate", "(8.4)/(8.6) SMC"),
    Mutation(CONTROL, "s = -law.lam * integral - error", "s = -law.lam * integral + error", "(8.8) SMC"),
    Mutation(CONTROL, "s = -law.lam * integral - error", "s = -integral - error", "(8.8) SMC"),
    Mutation(CONTROL, "integral += dt_s * (error - shortfall", "integral += (error - shortfall", "(8.8) SMC"),
    Mutation(CONTROL, SMC_TAU, SMC_TAU.replace("law.k_d * s +", "law.k_s * s +"), "(8.5)/(8.7)/(8.9) SMC"),
    Mutation(CONTROL, SMC_TAU, SMC_TAU.replace("s / law.phi", "s"), "(8.5)/(8.7)/(8.9) SMC"),
    Mutation(
        CONTROL, SMC_TAU, SMC_TAU.replace("max(-1.0, min(1.0,", "max(-2.0, min(2.0,"), "(8.5)/(8.7)/(8.9) SMC"
    ),
    Mutation(CONTROL, SMC_TAU, SMC_TAU.replace("+ law.bias_n", "- law.bias_n"), "(8.7) SMC g_z"),
    Mutation(CONTROL, "return buoyancy_n - weight", "return weight - buoyancy_n", "(8.7) SMC g_z"),
    Mutation(
        CONTROL,
        'integral_surface=dof in ("surge", "sway")',
        'integral_surface=dof in ("surge",)',
        "(8.8) SMC",
    ),
    # (8.25)-(8.28): super-twisting
    Mutation(CONTROL, STA_TAU, STA_TAU.replace("math.sqrt(abs(s))", "abs(s)"), "(8.25) STA"),
    Mutation(CONTROL, STA_TAU, STA_TAU.replace("+ v", "- v"), "(8.25) STA"),
    Mutation(CONTROL, STA_TAU, STA_TAU.replace(" * signum(s)", ""), "(8.25) STA"),
    Mutation(CONTROL, STA_V, STA_V.replace("* signum(s)", "* s"), "(8.25) STA"),
    Mutation(CONTROL, STA_V, STA_V.replace("v += dt_s * (", "v += ("), "(8.25) STA"),
    Mutation(
        CONTROL,
        "rate = law.omega * math.sqrt(law.gamma / 2.0)",
        "rate = law.omega * math.sqrt(law.gamma)",
        "(8.26) STA adaptation",
    ),
    Mutation(
        CONTROL,
        "rate = law.omega * math.sqrt(law.gamma / 2.0)",
        "rate = math.sqrt(law.gamma / 2.0)",
        "(8.26) STA adaptation",
    ),
    Mutation(
        CONTROL,
        "alpha_dot = rate if abs(s) > law.alpha_m else 0.0",
        "alpha_dot = rate if s > law.alpha_m else 0.0",
        "(8.26) STA adaptation",
    ),
    Mutation(
        CONTROL,
        "alpha_dot = rate if abs(s) > law.alpha_m else 0.0",
        "alpha_dot = rate if abs(s) > law.alpha_m else rate",
        "(8.26) STA adaptation",
    ),
    Mutation(
        CONTROL, "alpha = alpha + dt_s * alpha_dot", "alpha = alpha + alpha_dot", "(8.26) STA adaptation"
    ),
    Mutation(CONTROL, BETA, BETA.replace(" + law.lam", ""), "(8.27) STA beta"),
    Mutation(CONTROL, BETA, BETA.replace("4 * law.epsilon**2", "4 * law.epsilon"), "(8.27) STA beta"),
    Mutation(CONTROL, BETA, BETA.replace("2 * law.epsilon * alpha", "2 * alpha"), "(8.27) STA beta"),
    Mutation(
        CONTROL,
        "return 2 * law.epsilon * alpha\n",
        "return 2 * law.epsilon * alpha + law.lam\n",
        "Shtessel beta",
    ),
    Mutation(CONTROL, "rate * signum(abs(s) - law.alpha_m) if", "rate if", "Shtessel adaptation"),
    Mutation(CONTROL, "else law.eta", "else 0.0", "Shtessel adaptation"),
    Mutation(
        CONTROL,
        "s = error + (error_rate if law.use_rate else 0.0)",
        "s = error - (error_rate if law.use_rate else 0.0)",
        "(8.28) STA surface",
    ),
    Mutation(
        CONTROL,
        "s = error + (error_rate if law.use_rate else 0.0)",
        "s = error + error_rate",
        "(8.28) STA surface",
    ),
    Mutation(
        CONTROL, 'use_rate=dof in ("heading", "depth")', 'use_rate=dof in ("heading",)', "(8.28) STA surface"
    ),
    # (2.29): the saturating allocation
    Mutation(
        ALLOCATION,
        "W_inv @ B_h.T @ np.linalg.pinv(B_h @ W_inv @ B_h.T)",
        "B_h.T @ np.linalg.pinv(B_h @ B_h.T)",
        "allocation pseudo-inverse",
    ),
    Mutation(
        ALLOCATION,
        "np.where(healthy, 1.0 / w, 0.0)",
        "np.where(healthy, w, 0.0)",
        "allocation pseudo-inverse",
    ),
    # a failed thruster is removed twice over (its column of B and its W^-1), so one mutation undoes both
    Mutation(
        ALLOCATION, FAILED, "B_h = self.B\n        W_inv = np.diag(1.0 / w)", "allocation pseudo-inverse"
    ),
    Mutation(ALLOCATION, "s = min(s, (hi - b) / d)", "s = min(s, (hi + b) / d)", "allocation limits"),
    Mutation(ALLOCATION, "s = min(s, (lo - b) / d)", "s = min(s, (lo + b) / d)", "allocation limits"),
    Mutation(ALLOCATION, "s = min(s, (lo - b) / d)", "s = min(s, (-hi - b) / d)", "allocation limits"),
    Mutation(
        ALLOCATION, COMMON, COMMON.replace(" + B_pinv[i, 3] * tau[3]", ""), "allocation saturation scaling"
    ),
    Mutation(
        ALLOCATION,
        "x, y = tau[0] - push_x, tau[1] - push_y",
        "x, y = tau[0], tau[1]",
        "allocation saturation scaling",
    ),
    Mutation(
        ALLOCATION,
        "base = base + _max_scale(base, yaw, lo, hi) * yaw",
        "base = base + yaw",
        "allocation saturation scaling",
    ),
    Mutation(
        ALLOCATION, PRIMARY, PRIMARY.replace("kappa * B_pinv", "B_pinv"), "allocation saturation scaling"
    ),
    Mutation(
        ALLOCATION,
        "horizontal[i] = (1.0 - kappa) * B_pinv",
        "horizontal[i] = kappa * B_pinv",
        "allocation saturation scaling",
    ),
    Mutation(
        ALLOCATION, "return min(s_x, s_y), s_v, s_x", "return s_y, s_v, s_x", "allocation saturation scaling"
    ),
    Mutation(
        ALLOCATION, COMMAND, COMMAND.replace("math.sqrt(abs(f) / k)", "abs(f) / k"), "allocation commands"
    ),
    Mutation(ALLOCATION, "k = hi if f >= 0.0 else -lo", "k = hi", "allocation commands"),
]


def _clear_numba_caches() -> None:
    for pattern in ("*.nbi", "*.nbc"):
        for cache in (ROOT / "src").rglob(pattern):
            cache.unlink()


def run_module(module: str) -> tuple[int, str]:
    """Run one test module with numba off: (return code, the first failing test or "")."""
    _clear_numba_caches()
    env = {**os.environ, "NETPEN_NO_JIT": "1"}
    cmd = [sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider", "-n", "0", "-rf",
           "--hypothesis-seed=0", module]  # fmt: skip
    r = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
    failed = re.search(r"^FAILED \S+?::(\S+)", r.stdout, re.MULTILINE)
    return r.returncode, failed.group(1) if failed else ""


def apply_and_test(m: Mutation) -> str:
    """The test that caught ``m``, "NOT CAUGHT", or an error; the file is always restored."""
    path = ROOT / m.path
    source = path.read_text()
    count = source.count(m.original)
    if count != 1:
        return f"ERROR: snippet found {count} times"
    try:
        path.write_text(source.replace(m.original, m.mutated))
        code, test = run_module(TEST_MODULE[m.path])
    finally:
        path.write_text(source)
        _clear_numba_caches()
    if code == 0:
        return "NOT CAUGHT"
    return test if code == 1 and test else f"ERROR: pytest exit {code}"


def _cell(text: str) -> str:
    return "`" + " ".join(text.split()).replace("|", "\\|") + "`"


def main() -> int:
    """Run every mutation (or those whose law contains ``--only``) and print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", default="", help="run only the laws whose label contains this")
    parser.add_argument("--write", action="store_true", help=f"save the table to {TABLE.relative_to(ROOT)}")
    args = parser.parse_args()
    chosen = [m for m in MUTATIONS if args.only in m.law]
    for module in sorted({TEST_MODULE[m.path] for m in chosen}):
        code, test = run_module(module)
        if code != 0:
            print(f"{module} fails unmutated ({test or code}): fix it first", file=sys.stderr)
            return 2
    rows = ["| law | file | mutation | caught by |", "|---|---|---|---|"]
    missed = 0
    for m in chosen:
        result = apply_and_test(m)
        missed += not result.startswith("test_")
        caught = (
            f"`{TEST_MODULE[m.path].rsplit('/', 1)[1]}::{result}`" if result.startswith("test_") else result
        )
        rows.append(
            f"| {m.law} | {Path(m.path).name} | {_cell(m.original)} -> {_cell(m.mutated)} | {caught} |"
        )
        print(rows[-1], flush=True)
    summary = f"{len(chosen) - missed} of {len(chosen)} mutations caught by the law's own test module."
    print(summary)
    if args.write:
        header = (
            "# Mutations of the brain's laws\n\n"
            "Generated by `benchmarks/law_mutations.py`; regenerate with\n"
            "`.venv/bin/python benchmarks/law_mutations.py --write`. Each row changes one term of a\n"
            "law's source and runs only that law's own test module (numba off).\n\n"
        )
        TABLE.write_text(header + "\n".join(rows) + "\n\n" + summary + "\n")
    return 1 if missed else 0


if __name__ == "__main__":
    sys.exit(main())
