"""Vehicle configuration: what is known about a vehicle *before* it dives.

Both halves use it, each with its own object: the world to simulate the vehicle
(the scenario's [vehicle] file, scaled by [world.vehicle_error]: the truth), the
brain to allocate thrust and to scale feedforward by inertia (the scenario's
[brain] file, by default the same file unscaled: the team's best estimate),
exactly as an onboard computer carries the vehicle's configuration. It holds no
state.

One TOML file per vehicle (``netpen/vehicles/<name>.toml``); a user adds a
vehicle by writing a file, not code. ``load_vehicle_config`` accepts a preset
name or a path.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from netpen.frames import skew

GRAVITY_MPS2 = 9.81
# Sea water at a net-pen site (35 PSU, 5-15 C: 1026-1027 kg/m^3; the usual round value)
SEA_WATER_DENSITY_KGPM3 = 1025.0
VEHICLE_DIR = Path(__file__).parent / "vehicles"


def _readonly(a) -> np.ndarray:
    arr = np.array(a, dtype=float)
    arr.flags.writeable = False
    return arr


@dataclass(frozen=True)
class ThrusterConfig:
    """Thruster geometry and limits of one vehicle.

    Attributes
    ----------
    names : tuple of str
        Thruster names, in the vehicle file's order.
    positions_m : numpy.ndarray, shape (n_thrusters, 3)
        r_i, position of each thruster in {b}, m.
    directions : numpy.ndarray, shape (n_thrusters, 3)
        d_i, unit thrust direction of each thruster in {b}.
    max_forward_n, max_reverse_n : float
        Largest forward and reverse thrust of one thruster, N (both positive).
    time_constant_s : float
        First-order time constant of the thruster's response to a command, s.
    """

    names: tuple[str, ...]
    positions_m: np.ndarray
    directions: np.ndarray
    max_forward_n: float
    max_reverse_n: float
    time_constant_s: float

    @property
    def count(self) -> int:
        """Number of thrusters."""
        return len(self.names)

    @property
    def configuration_matrix(self) -> np.ndarray:
        """T (6 x n_thrusters): tau = T @ f, columns [d_i; r_i x d_i] in {b} (2.29)."""
        forces = self.directions
        moments = np.cross(self.positions_m, self.directions)
        return np.vstack([forces.T, moments.T])


@dataclass(frozen=True)
class VehicleConfig:
    """Parameters of one vehicle (SPEC §2); matrices are 6x6 in SNAME order [X Y Z K M N], in {b}.

    Attributes
    ----------
    name, description : str
        Vehicle name and a one-line description.
    mass_kg : float
        Dry mass, kg.
    M_RB : numpy.ndarray, shape (6, 6)
        Rigid-body mass matrix about the CO (2.13), kg and kg m^2.
    M_A : numpy.ndarray, shape (6, 6)
        Added-mass matrix, kg and kg m^2.
    D_linear : numpy.ndarray, shape (6,)
        Diagonal of the linear damping D, N s/m and N m s/rad.
    D_quadratic : numpy.ndarray, shape (6,)
        Quadratic damping coefficients of D_n(nu_r), N s^2/m^2 and N m s^2/rad^2.
    weight_n, buoyancy_n : float
        W = m g and B, N.
    r_g_m, r_b_m : numpy.ndarray, shape (3,)
        Centres of gravity and buoyancy in {b}, m.
    thrusters : ThrusterConfig
        Thruster geometry and limits.
    p_dvl_b_m : numpy.ndarray, shape (3,)
        DVL position in {b}, m.
    hull_size_m : numpy.ndarray, shape (3,)
        Outer size of the vehicle (length along x_b, width along y_b, height along z_b), m:
        the box centred on the CO that touches the net (``[hull] size_m``; without it, a cube
        of the displaced volume, :func:`default_hull_size_m`).
    """

    name: str
    description: str
    mass_kg: float
    M_RB: np.ndarray
    M_A: np.ndarray
    D_linear: np.ndarray  # diag of D, (6,)
    D_quadratic: np.ndarray  # coefficients of D_n(nu_r), (6,)
    weight_n: float
    buoyancy_n: float
    r_g_m: np.ndarray
    r_b_m: np.ndarray
    thrusters: ThrusterConfig
    p_dvl_b_m: np.ndarray  # DVL position in {b}
    hull_size_m: np.ndarray | None = None  # [length, width, height]; None: default_hull_size_m

    @property
    def M(self) -> np.ndarray:
        """Total mass matrix M = M_RB + M_A, shape (6, 6), in {b}."""
        return self.M_RB + self.M_A


def default_hull_size_m(buoyancy_n: float) -> np.ndarray:
    """The hull of a vehicle file without ``[hull]``: a cube of the displaced volume B / (rho g).

    Parameters
    ----------
    buoyancy_n : float
        B, N.

    Returns
    -------
    numpy.ndarray, shape (3,)
        [length, width, height], m (all equal).
    """
    edge = (buoyancy_n / (SEA_WATER_DENSITY_KGPM3 * GRAVITY_MPS2)) ** (1.0 / 3.0)
    return _readonly([edge, edge, edge])


def rigid_body_mass_matrix(mass_kg: float, inertia_diag: np.ndarray, r_g: np.ndarray) -> np.ndarray:
    """Rigid-body mass matrix M_RB about the CO with the CG at r_g, Fossen (2.13).

    Parameters
    ----------
    mass_kg : float
        Mass, kg.
    inertia_diag : array_like, shape (3,)
        Principal moments of inertia [I_x, I_y, I_z] about the CG, kg m^2.
    r_g : array_like, shape (3,)
        CG position in {b}, m.

    Returns
    -------
    numpy.ndarray, shape (6, 6)
        M_RB in {b}, SNAME order.
    """
    S = skew(np.asarray(r_g, dtype=float))
    M = np.zeros((6, 6))
    M[:3, :3] = mass_kg * np.eye(3)
    M[:3, 3:] = -mass_kg * S
    M[3:, :3] = mass_kg * S
    M[3:, 3:] = np.diag(inertia_diag) - mass_kg * S @ S
    return M


def _diag_or_matrix(value) -> np.ndarray:
    arr = np.array(value, dtype=float)
    return np.diag(arr) if arr.ndim == 1 else arr


def available_vehicles() -> list[str]:
    """Names of the preset vehicles shipped in ``netpen/vehicles``.

    Returns
    -------
    list of str
        Preset names (file stems), sorted.
    """
    return sorted(p.stem for p in VEHICLE_DIR.glob("*.toml"))


def vehicle_file(name_or_path: str | Path) -> Path:
    """The TOML file of a preset name (``"argus-mini"``) or a path.

    Parameters
    ----------
    name_or_path : str or pathlib.Path
        A preset name (no suffix) or the path of a vehicle file.

    Returns
    -------
    pathlib.Path
        The vehicle file.

    Raises
    ------
    FileNotFoundError
        When no such preset or file exists (the message lists the presets).
    """
    path = Path(name_or_path)
    if not path.suffix:
        path = VEHICLE_DIR / f"{name_or_path}.toml"
    if not path.is_file():
        raise FileNotFoundError(
            f"vehicle {str(name_or_path)!r} not found (presets: {', '.join(available_vehicles())})"
        )
    return path


def read_vehicle_file(name_or_path: str | Path) -> dict:
    """The raw tables of a vehicle file (what :func:`vehicle_config_from_dict` reads).

    Parameters
    ----------
    name_or_path : str or pathlib.Path
        A preset name or the path of a vehicle file.

    Returns
    -------
    dict
        The parsed TOML tables.
    """
    with vehicle_file(name_or_path).open("rb") as fh:
        return tomllib.load(fh)


def load_vehicle_config(name_or_path: str | Path) -> VehicleConfig:
    """Load a vehicle by preset name (``"argus-mini"``) or from a TOML file path.

    Parameters
    ----------
    name_or_path : str or pathlib.Path
        A preset name or the path of a vehicle file; its stem names the vehicle when the file
        has no ``name``.

    Returns
    -------
    VehicleConfig
        The vehicle.
    """
    return vehicle_config_from_dict(read_vehicle_file(name_or_path), Path(name_or_path).stem)


def vehicle_config_from_dict(raw: dict, default_name: str = "vehicle") -> VehicleConfig:
    """A vehicle from the tables of a vehicle file.

    Parameters
    ----------
    raw : dict
        Tables ``[rigid_body]``, ``[hydrodynamics]``, ``[thrusters]`` with ``[[thrusters.unit]]``,
        ``[dvl]`` and optionally ``[hull]``, in the vehicle file's units (kg, kg m^2, m, N, s).
    default_name : str
        Name used when ``raw`` has no ``name``.

    Returns
    -------
    VehicleConfig
        The vehicle; thruster directions are normalised to unit length and all arrays are
        read-only.

    Raises
    ------
    KeyError
        Naming a missing key.
    """
    rb, hydro, thr = raw["rigid_body"], raw["hydrodynamics"], raw["thrusters"]
    mass = float(rb["mass_kg"])
    r_g = np.array(rb.get("r_g_m", [0.0, 0.0, 0.0]), dtype=float)
    weight = mass * GRAVITY_MPS2
    buoyancy = weight / float(rb["weight_over_buoyancy"])
    units = thr["unit"]
    directions = np.array([u["direction"] for u in units], dtype=float)
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    thrusters = ThrusterConfig(
        names=tuple(u["name"] for u in units),
        positions_m=_readonly([u["position_m"] for u in units]),
        directions=_readonly(directions),
        max_forward_n=float(thr["max_forward_n"]),
        max_reverse_n=float(thr["max_reverse_n"]),
        time_constant_s=float(thr["time_constant_s"]),
    )
    return VehicleConfig(
        name=raw.get("name", default_name),
        description=raw.get("description", ""),
        mass_kg=mass,
        M_RB=_readonly(rigid_body_mass_matrix(mass, np.array(rb["inertia_kgm2"]), r_g)),
        M_A=_readonly(_diag_or_matrix(hydro["added_mass"])),
        D_linear=_readonly(hydro["linear_damping"]),
        D_quadratic=_readonly(hydro["quadratic_damping"]),
        weight_n=weight,
        buoyancy_n=buoyancy,
        r_g_m=_readonly(r_g),
        r_b_m=_readonly(rb.get("r_b_m", [0.0, 0.0, 0.0])),
        thrusters=thrusters,
        p_dvl_b_m=_readonly(raw["dvl"]["position_m"]),
        hull_size_m=_readonly(raw["hull"]["size_m"]) if "hull" in raw else default_hull_size_m(buoyancy),
    )
