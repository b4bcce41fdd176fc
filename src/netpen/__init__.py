"""netpen: autonomous DVL-based inspection of aquaculture net pens by ROV.

Library use::

    import netpen
    scenario = netpen.load_scenario("examples/default-cage.toml")
    result = netpen.simulate(scenario, out_dir="runs/demo")
    result.metrics["crosstrack_true_max_abs_m"]

    model = netpen.vehicle_model("argus-mini")
    eta_dot, nu_dot = model.derivative(eta, nu, tau, current_ned)
"""

from __future__ import annotations

__version__ = "0.1.0"

__all__ = [
    "Scenario",
    "ScenarioError",
    "SimResult",
    "default_scenario",
    "jonswap",
    "load_scenario",
    "read_log",
    "simulate",
    "vehicle_model",
]


def __getattr__(name: str):
    # Nothing is imported with the package itself: the command line's entry point installs its
    # signal handlers before anything heavy loads (pydantic for the schema, numba and pyarrow
    # for the simulator).
    if name in ("Scenario", "ScenarioError", "default_scenario", "load_scenario"):
        from netpen import scenario

        return getattr(scenario, name)
    if name in ("simulate", "SimResult"):
        from netpen.sim import runner

        return getattr(runner, name)
    if name == "jonswap":
        from netpen.world.waves import jonswap

        return jonswap
    if name == "read_log":
        from netpen.sim.log import read_log

        return read_log
    if name == "vehicle_model":
        from netpen.world.vehicle import vehicle_model

        return vehicle_model
    raise AttributeError(f"module 'netpen' has no attribute {name!r}")
