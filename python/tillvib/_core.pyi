"""Type stubs of the tillvib._core extension module (checked by mypy.stubtest in CI)."""

from collections.abc import Callable, Sequence
from typing import Any, ClassVar, final

import numpy as np
import numpy.typing as npt
from typing_extensions import Self, disjoint_base

__version__: str
"""The package version (the Cargo workspace's, ``CARGO_PKG_VERSION``)."""

class TillvibError(Exception):
    """Base class of every tillvib error."""

    parameter: str | None
    """The parameter at fault, by its documented name (``"l_ab"``, ``"field.band"``), or None."""
    value: str | None
    """The offending value as given, rendered as text, or None."""
    fix: str | None
    """What to do instead: the valid range or the choices, or None."""
    path: str | None
    """The file the value was read from (a campaign or study TOML, a CSV), or None."""
    line: int | None
    """The line of ``path`` the value was read from, or None."""

class ParameterError(TillvibError):
    """An input is invalid, unknown or missing; the message names it, its value and the fix."""

class UnstableError(TillvibError):
    """The system has no stable static position or no static equilibrium."""

class IntegrationError(TillvibError):
    """A time integration cannot proceed: a step too large, or a diverging run."""

    run: int | None
    """The run (of its campaign) that failed, or None."""
    time: float | None
    """The simulated time at which it failed, s, or None."""
    safe_dt: float | None
    """A time step that would be stable for this run, s, when the step was too large; else None."""

class ConvergenceError(TillvibError):
    """An iterative computation (equilibrium, identification) did not converge."""

def memory_budget() -> int:
    """The memory budget in bytes (`tillvib::budget`): what any single call may allocate."""

def check_memory(parameter: str, value: object, bytes: float, what: str) -> None:
    """Refuses an estimated allocation of `bytes` over the memory budget with a
    `ParameterError` naming `parameter` = `value` and saying what it is for.
    """

# ---- paper (docs/model.md §1) ----

from collections.abc import Iterator  # noqa: E402

_F64 = npt.NDArray[np.float64]

PAPER_QUANTITIES: tuple[str, ...]

@final
class PaperInputSpec:
    """One input of (7)–(10): its name, the paper's symbol, where its value comes from,
    unit, validity rule and note.
    """

    @property
    def name(self) -> str:
        """The name used everywhere in tillvib (keyword arguments, tables)."""
    @property
    def symbol(self) -> str:
        """The symbol as the paper prints it."""
    @property
    def default(self) -> float | None:
        """The default value, or None when it defaults to another input (`same_as`) or is
        `required`.
        """
    @property
    def same_as(self) -> str | None:
        """The input whose resolved value this one takes when not given, or None."""
    @property
    def required(self) -> str | None:
        """For an input without a default: where a value can come from; else None."""
    @property
    def unit(self) -> str:
        """The unit as printed in the paper's Table 1 (the formulas use the numbers as printed)."""
    @property
    def rule(self) -> str:
        """The validity rule: "finite", "positive" or "non-negative"."""
    @property
    def in_table1(self) -> bool:
        """True for the 21 inputs that Table 1 gives."""
    @property
    def note(self) -> str:
        """What the input is."""

@final
class PaperInputs:
    """Every input of (7)–(10), resolved against the defaults and validated."""

    @property
    def l_ab(self) -> float:
        """The input `l_ab` (see `tillvib.paper.INPUTS` for its symbol, unit and note)."""
    @property
    def l_be(self) -> float:
        """The input `l_be` (see `tillvib.paper.INPUTS` for its symbol, unit and note)."""
    @property
    def l_bd(self) -> float:
        """The input `l_bd` (see `tillvib.paper.INPUTS` for its symbol, unit and note)."""
    @property
    def l_bd1(self) -> float:
        """The input `l_bd1` (see `tillvib.paper.INPUTS` for its symbol, unit and note)."""
    @property
    def l_on(self) -> float:
        """The input `l_on` (see `tillvib.paper.INPUTS` for its symbol, unit and note)."""
    @property
    def l_bn(self) -> float:
        """The input `l_bn` (see `tillvib.paper.INPUTS` for its symbol, unit and note)."""
    @property
    def l_od(self) -> float:
        """The input `l_od` (see `tillvib.paper.INPUTS` for its symbol, unit and note)."""
    @property
    def l_o1d1(self) -> float:
        """The input `l_o1d1` (see `tillvib.paper.INPUTS` for its symbol, unit and note)."""
    @property
    def k3(self) -> float:
        """The input `k3` (see `tillvib.paper.INPUTS` for its symbol, unit and note)."""
    @property
    def k_k(self) -> float:
        """The input `k_k` (see `tillvib.paper.INPUTS` for its symbol, unit and note)."""
    @property
    def c3(self) -> float:
        """The input `c3` (see `tillvib.paper.INPUTS` for its symbol, unit and note)."""
    @property
    def phi0_deg(self) -> float:
        """The input `phi0_deg` (see `tillvib.paper.INPUTS` for its symbol, unit and note)."""
    @property
    def gamma0_deg(self) -> float:
        """The input `gamma0_deg` (see `tillvib.paper.INPUTS` for its symbol, unit and note)."""
    @property
    def theta0_deg(self) -> float:
        """The input `theta0_deg` (see `tillvib.paper.INPUTS` for its symbol, unit and note)."""
    @property
    def rho0_deg(self) -> float:
        """The input `rho0_deg` (see `tillvib.paper.INPUTS` for its symbol, unit and note)."""
    @property
    def d0_deg(self) -> float:
        """The input `d0_deg` (see `tillvib.paper.INPUTS` for its symbol, unit and note)."""
    @property
    def d01_deg(self) -> float:
        """The input `d01_deg` (see `tillvib.paper.INPUTS` for its symbol, unit and note)."""
    @property
    def m3(self) -> float:
        """The input `m3` (see `tillvib.paper.INPUTS` for its symbol, unit and note)."""
    @property
    def p_z(self) -> float:
        """The input `p_z` (see `tillvib.paper.INPUTS` for its symbol, unit and note)."""
    @property
    def r_k(self) -> float:
        """The input `r_k` (see `tillvib.paper.INPUTS` for its symbol, unit and note)."""
    @property
    def p_x(self) -> float:
        """The input `p_x` (see `tillvib.paper.INPUTS` for its symbol, unit and note)."""
    @property
    def c1(self) -> float:
        """The input `c1` (see `tillvib.paper.INPUTS` for its symbol, unit and note)."""
    @property
    def k1(self) -> float:
        """The input `k1` (see `tillvib.paper.INPUTS` for its symbol, unit and note)."""
    @property
    def q(self) -> float:
        """The input `q` (see `tillvib.paper.INPUTS` for its symbol, unit and note)."""
    @property
    def r_x(self) -> float:
        """The input `r_x` (see `tillvib.paper.INPUTS` for its symbol, unit and note)."""
    @property
    def r_z(self) -> float:
        """The input `r_z` (see `tillvib.paper.INPUTS` for its symbol, unit and note)."""
    @property
    def r_k1(self) -> float:
        """The input `r_k1` (see `tillvib.paper.INPUTS` for its symbol, unit and note)."""
    @property
    def L_ON(self) -> float:
        """The input `L_ON` (see `tillvib.paper.INPUTS` for its symbol, unit and note)."""
    @property
    def L_OD(self) -> float:
        """The input `L_OD` (see `tillvib.paper.INPUTS` for its symbol, unit and note)."""
    @property
    def L_O1D1(self) -> float:
        """The input `L_O1D1` (see `tillvib.paper.INPUTS` for its symbol, unit and note)."""
    @property
    def theta_deg(self) -> float:
        """The input `theta_deg` (see `tillvib.paper.INPUTS` for its symbol, unit and note)."""
    def __getitem__(self, name: str, /) -> float: ...
    def __contains__(self, name: str, /) -> bool: ...
    def __len__(self) -> int: ...
    def __iter__(self) -> Iterator[str]: ...
    def get(self, name: str, default: float | None = None) -> float | None:
        """The value of the input `name`, or `default` if there is no such input."""
    def keys(self) -> list[str]:
        """The input names, in the order of `tillvib.paper.INPUTS`."""
    def values(self) -> list[float]:
        """The values, in the order of `keys()`."""
    def items(self) -> list[tuple[str, float]]:
        """(name, value) pairs, in the order of `keys()`."""
    def to_dict(self) -> dict[str, float]:
        """A new dict of name → value (to change some and pass them on as inputs)."""

@final
class PaperCoefficients:
    """a, b, c, d of equation (6), a φ̈ + b φ̇ + c φ = d."""

    def __new__(cls, a: float, b: float, c: float, d: float) -> Self: ...
    @property
    def a(self) -> float:
        """Inertia coefficient, (7)."""
    @property
    def b(self) -> float:
        """Damping coefficient, (8)."""
    @property
    def c(self) -> float:
        """Stiffness coefficient, (9)."""
    @property
    def d(self) -> float:
        """Right-hand side, (10)."""
    def as_tuple(self) -> tuple[float, float, float, float]:
        """(a, b, c, d)."""
    def scaled(self, factor: float) -> PaperCoefficients:
        """All four times `factor` (the same equation (6))."""

@final
class PaperCharacteristicPoint:
    """A characteristic point: its time T (s), φ there (rad), Δz (m) and H = |Δz| (m)."""

    UNITS: ClassVar[tuple[tuple[str, str], ...]]
    def _repr_html_(self) -> str: ...
    @property
    def time(self) -> float:
        """T: its time, s."""
    @property
    def phi(self) -> float:
        """φ there, rad."""
    @property
    def delta_z(self) -> float:
        """Δz there, m (signed)."""
    @property
    def height(self) -> float:
        """H = |Δz|, m."""

@final
class PaperCharacteristicPoints:
    """The regime of (6) and its points A (first extremum of φ) and B (second); `A` and `B`
    are None when the response is aperiodic, and `statement` says so.
    """

    UNITS: ClassVar[tuple[tuple[str, str], ...]]
    def _repr_html_(self) -> str: ...
    @property
    def regime(self) -> str:
        """ "underdamped", "critically damped" or "overdamped"."""
    @property
    def phi_inf(self) -> float:
        """φ∞ = d/c, rad."""
    @property
    def n(self) -> float:
        """n = b/(2a), 1/s."""
    @property
    def k(self) -> float:
        """k = √(c/a), rad/s."""
    @property
    def damped_frequency(self) -> float | None:
        """ω_d, rad/s, when underdamped; else None."""
    @property
    def A(self) -> PaperCharacteristicPoint | None:
        """The first extremum of φ (None when aperiodic)."""
    @property
    def B(self) -> PaperCharacteristicPoint | None:
        """The second extremum of φ (None when aperiodic)."""
    @property
    def statement(self) -> str:
        """A sentence for a user: the points, or why there are none."""
    @property
    def periodic(self) -> bool:
        """True when A and B exist (underdamped)."""
    def value(self, quantity: str) -> float | None:
        """H_A, T_A, H_B or T_B (None when aperiodic); another name is a ParameterError."""

@final
class PaperPublishedCell:
    """One published number of Tables 2–4, with its provenance."""

    @property
    def table(self) -> int:
        """The paper's table number (2, 3 or 4)."""
    @property
    def variable(self) -> str:
        """The input the table varies: "l_ab", "l_be" or "m3"."""
    @property
    def value_of_variable(self) -> float:
        """Its value in this column."""
    @property
    def point(self) -> str:
        """The paper's row label: A1/B1 (Table 2), A2/B2 (Table 3), A3/B3 (Table 4)."""
    @property
    def point_kind(self) -> str:
        """ "A" (first extremum) or "B" (second)."""
    @property
    def quantity(self) -> str:
        """ "H" (|Δz|, m) or "T" (time, s)."""
    @property
    def value(self) -> float:
        """The number."""
    @property
    def printed(self) -> str:
        """The number exactly as printed (its digits give its resolution)."""
    @property
    def key(self) -> str:
        """H_A, T_A, H_B or T_B."""
    @property
    def label(self) -> str:
        """Where it is printed, e.g. "Table 3, l_be = 0.25, A2 H"."""

@final
class PaperStudyCell:
    """A published cell beside the model's value and their relative difference."""

    @property
    def table(self) -> int:
        """The paper's table number (2, 3 or 4)."""
    @property
    def variable(self) -> str:
        """The input the table varies."""
    @property
    def value_of_variable(self) -> float:
        """Its value in this variant."""
    @property
    def point(self) -> str:
        """The paper's row label (A1, B1, A2, ...)."""
    @property
    def quantity(self) -> str:
        """H_A, T_A, H_B or T_B."""
    @property
    def published(self) -> float:
        """The published number."""
    @property
    def printed(self) -> str:
        """The published number exactly as printed."""
    @property
    def model(self) -> float | None:
        """The model's value, or None when the model has no such point."""
    @property
    def relative_difference(self) -> float | None:
        """(model − published)/published, or None when the model has no such point."""

@final
class PaperStudyRow:
    """One variant of the study of Tables 2–4: its inputs, coefficients, points (or why
    there are none) and the published cells beside the model's values.
    """

    @property
    def table(self) -> int:
        """The table of this variant (2, 3 or 4)."""
    @property
    def variable(self) -> str:
        """The varied input: "l_ab", "l_be" or "m3"."""
    @property
    def value(self) -> float:
        """Its value."""
    @property
    def inputs(self) -> PaperInputs:
        """The resolved inputs of this variant."""
    @property
    def coefficients(self) -> PaperCoefficients:
        """a, b, c, d."""
    @property
    def points(self) -> PaperCharacteristicPoints | None:
        """The model's points, or None when there are none (statically unstable, invalid)."""
    @property
    def note(self) -> str:
        """The points' statement, or the error that prevented them."""
    @property
    def statically_unstable(self) -> bool:
        """True when this variant has no stable static position (c ≤ 0)."""
    @property
    def c1_threshold(self) -> float:
        """The c1 above which this variant is statically stable (c > 0)."""
    @property
    def cells(self) -> tuple[PaperStudyCell, ...]:
        """The published cells of this variant (H_A, T_A, H_B, T_B) beside the model."""

def paper_input_specs() -> list[PaperInputSpec]:
    """Every input, in the order of the core."""

def paper_resolve(inputs: dict[str, float]) -> PaperInputs:
    """Every input resolved against the defaults and validated."""

def paper_coefficients(inputs: dict[str, float]) -> PaperCoefficients:
    """(a, b, c, d) by (7)–(10) as printed."""

def paper_c1_threshold(inputs: dict[str, float]) -> float:
    """The c1 above which c > 0 for these inputs (the given c1 is ignored)."""

def paper_transient(t: _F64, a: float, b: float, c: float, d: float) -> _F64:
    """φ(t) of (6) from rest, exact in every regime."""

def paper_displacement(
    t: _F64, a: float, b: float, c: float, d: float, l_ab: float, phi0_deg: float
) -> _F64:
    """Δz(t) = l_AB [sin(φ₀ + φ(t)) − sin(φ₀ + φ∞)], m."""

def paper_characteristic_points(
    a: float, b: float, c: float, d: float, l_ab: float, phi0_deg: float
) -> PaperCharacteristicPoints:
    """Regime, φ∞, n, k, ω_d and the points A and B (or None), with a statement."""

def paper_points_of_inputs(inputs: dict[str, float]) -> PaperCharacteristicPoints:
    """The characteristic points of resolved inputs (statically unstable: UnstableError with
    the c1 needed).
    """

def paper_frequency_response(
    omega: _F64, a: float, b: float, c: float, d: float
) -> tuple[_F64, _F64]:
    """(|X/F|, arg X/F) of (6) at each ω."""

def paper_transient_spectrum(omega: _F64, a: float, b: float, c: float, d: float) -> _F64:
    """The normalised (peak 1) amplitude spectrum of φ(t) − φ∞ at each ω."""

def paper_spectrum_peak_frequency(a: float, b: float, c: float, d: float) -> float:
    """The ω at which the transient's amplitude spectrum peaks."""

def paper_published() -> list[PaperPublishedCell]:
    """The published cells of Tables 2–4."""

def paper_study(inputs: dict[str, float]) -> list[PaperStudyRow]:
    """The study's twelve variants beside the published cells."""

# ---- mechanism (docs/model.md §2) ----

IMPLEMENT_PRESETS: list[str]
CARRIER_PRESETS: list[str]
CARRIER_PARAMETERS: list[str]
CARRIER_PARAMETER_UNITS: dict[str, str]
IMPLEMENT_PARAMETERS: list[str]
IMPLEMENT_PARAMETER_ALIASES: list[str]
ROLLER_PARAMETERS: list[str]
PAIR_COMPONENTS: list[str]
IMPLEMENT_PARAMETER_UNITS: dict[str, str]
ROLLER_PARAMETER_UNITS: dict[str, str]
SOIL_FORCE_PARAMETERS: list[str]
SOIL_FORCE_PARAMETER_UNITS: dict[str, str]
SOIL_FORCE_D497: dict[str, dict[str, Any]]
VARIANCE_RTOL: float
_C128 = npt.NDArray[np.complex128]

@final
class Evaluation:
    """The nonlinear model evaluated at one state (docs/model.md §2.3)."""
    @property
    def qdd(self) -> _F64:
        """Generalized accelerations q̈, rad/s² (one per coordinate)."""
    @property
    def roller_force(self) -> _F64:
        """Roller forces (front, rear), N: unilateral, never negative."""
    @property
    def depth(self) -> float:
        """Working depth h_W = ξ_W − Z_W at this state, m."""

@final
class Equilibrium:
    """A static equilibrium (docs/model.md §2.4)."""

    UNITS: ClassVar[tuple[tuple[str, str], ...]]
    def _repr_html_(self) -> str: ...
    @property
    def q(self) -> _F64:
        """q* = (φ*, γ*) for a pin hitch or (φ*,) for a parallelogram, rad."""
    @property
    def roller_load(self) -> _F64:
        """Static roller loads, front then rear, N."""
    @property
    def penetration(self) -> _F64:
        """Roller penetrations δ*, m (negative: clear of the soil)."""
    @property
    def in_contact(self) -> tuple[bool, bool]:
        """Whether each roller touches the soil."""
    @property
    def working_depth(self) -> float:
        """h_W* = ξ_W − Z_W*, m."""
    @property
    def residual(self) -> float:
        """Largest generalized-force residual over m g l_ab."""
    @property
    def warnings(self) -> list[str]:
        """Warnings, e.g. a lifted roller."""

@final
class Mode:
    """One mode of the linear model (docs/model.md §2.4)."""

    UNITS: ClassVar[tuple[tuple[str, str], ...]]
    def _repr_html_(self) -> str: ...
    @property
    def natural_frequency(self) -> float:
        """f_n = |λ|/(2π), Hz."""
    @property
    def damping_ratio(self) -> float:
        """ζ = −Re λ/|λ|."""
    @property
    def damped_frequency(self) -> float:
        """Im λ/(2π), Hz (0 if overdamped)."""
    @property
    def eigenvalue(self) -> complex:
        """λ (Im λ ≥ 0), 1/s."""
    @property
    def shape(self) -> _C128:
        """Mode shape in q, largest component 1."""
    @property
    def overdamped(self) -> bool:
        """A real eigenvalue: a non-oscillating motion."""

@final
class SpectralVariance:
    """Spectral variances of the linear model over a field, and the Gaussian figures that
    follow from them (docs/model.md §2.4, §2.8).
    """
    @property
    def depth(self) -> float:
        """σ² of the depth deviation, m²."""
    @property
    def depth_rms(self) -> float:
        """σ_h, the RMS depth deviation, m."""
    @property
    def roller_force(self) -> _F64:
        """σ² of each roller's linear force (front, rear), N²."""
    @property
    def roller_force_rms(self) -> _F64:
        """σ_F of each roller, N."""
    @property
    def roller_load(self) -> _F64:
        """Static roller loads F*, N."""
    @property
    def liftoff_probability(self) -> _F64:
        """P(F_i < 0) = ½ erfc(F_i*/(σ_F,i √2)) of each roller."""
    @property
    def nodes(self) -> int:
        """Gauss–Legendre nodes per piece at which the quadrature converged."""
    @property
    def pieces(self) -> int:
        """Pieces of the composite rule."""
    def exceedance_probability(self, tolerance: float) -> float:
        """P(|Δh| > tolerance) = erfc(tolerance/(σ_h √2)), tolerance in m."""

@final
class Coefficients:
    """a φ̈ + b φ̇ + c φ = d + b_u·u + b_du·u̇: the consistent single-coordinate equation of a
    parallelogram implement (docs/model.md §2.4), the counterpart of the paper's (6).
    """
    @property
    def a(self) -> float:
        """m l_ab², kg·m²."""
    @property
    def b(self) -> float:
        """N·m·s/rad."""
    @property
    def c(self) -> float:
        """N·m/rad."""
    @property
    def d(self) -> float:
        """c φ*, N·m: the static solution d/c is the nonlinear equilibrium."""
    @property
    def b_u(self) -> _F64:
        """Stiffness inputs of (ξ_O, ξ_O₁, ξ_W), N·m/m."""
    @property
    def b_du(self) -> _F64:
        """Damping inputs of (ξ̇_O, ξ̇_O₁, ξ̇_W), N·m·s/m."""

@final
class LinearModel:
    """M₀ Δq̈ + C Δq̇ + K Δq = B u + B_d u̇ with u = (ξ_O, ξ_O₁, ξ_W): the exact linear model
    about the flat-soil equilibrium (docs/model.md §2.4), with its responses.
    """
    @property
    def dof(self) -> int:
        """Number of coordinates (2 pin, 1 parallelogram)."""
    @property
    def m(self) -> _F64:
        """Mass matrix M(q*), (dof, dof)."""
    @property
    def c(self) -> _F64:
        """Damping matrix −∂Q/∂q̇, (dof, dof)."""
    @property
    def k(self) -> _F64:
        """Stiffness matrix −∂Q/∂q, (dof, dof)."""
    @property
    def b(self) -> _F64:
        """∂Q/∂ξ of the three soil inputs, (dof, 3)."""
    @property
    def bd(self) -> _F64:
        """∂Q/∂ξ̇ of the three soil inputs, (dof, 3)."""
    @property
    def depth_q(self) -> _F64:
        """∂Z_W/∂q at q*: the depth deviation is u_W − depth_q · Δq."""
    @property
    def roller_q(self) -> _F64:
        """(2, dof): ∂Z_i/∂q of each roller axle at q*."""
    @property
    def roller_stiffness(self) -> _F64:
        """Tangent contact stiffness k p δ*^(p−1) of each roller, N/m (0 if lifted)."""
    @property
    def roller_damping(self) -> _F64:
        """Contact damping of each roller, N·s/m (0 if lifted)."""
    @property
    def equilibrium(self) -> Equilibrium:
        """The equilibrium linearised about."""
    def carrier_system(self) -> tuple[_F64, _F64, _F64, _F64, _F64, _F64, _F64] | None:
        """The implement on its carrier as the engine assembles it (docs/model.md §2.11):
        `(M, C, K, B, B_d, depth, roller)` of M s̈ + C ṡ + K s = B u + B_d u̇ in
        s = (Δq, z_c, θ_c) with u = (ξ_O, ξ_O₁, ξ_W, ξ_f, ξ_r), Δh = u_W − depth · s and
        each roller axle's height deviations roller · s; None without a carrier.
        """
    def state_matrix(self) -> _F64:
        """[[0, I], [−M⁻¹K, −M⁻¹C]] of the state (Δq, Δq̇)."""
    def modes(self) -> list[Mode]:
        """Natural frequencies, damping ratios and shapes, slowest first."""
    def track_delays(self, speed: float) -> tuple[float, float, float]:
        """Delays τ of O, O₁, W behind the front-most point at `speed` (m/s), s."""
    def depth_frf(self, freq_hz: _F64, speed: float) -> _C128:
        """Complex transfer H from the soil track to the depth deviation at `freq_hz` (Hz,
        any shape) at travel speed `speed` (m/s), with the track delays; same shape.
        """
    def roller_force_frf(self, freq_hz: _F64, speed: float) -> _C128:
        """Complex transfers from the soil track to each roller's linear force, N/m, at
        `freq_hz` (any shape): shape `freq_hz.shape + (2,)`, front then rear.
        """
    def depth_spectrum(self, freq_hz: _F64, speed: float, field: Field) -> _F64:
        """One-sided PSD of the depth deviation over `field`, m²/Hz, at `freq_hz` (any
        shape): S(f) = |H(2πf)|² G_d(f/V₀)/V₀.
        """
    def roller_force_spectrum(self, freq_hz: _F64, speed: float, field: Field) -> _F64:
        """One-sided PSDs of the roller forces over `field`, N²/Hz: shape
        `freq_hz.shape + (2,)`.
        """
    def variance(self, speed: float, field: Field, rtol: float = ...) -> SpectralVariance:
        """Variances of the depth deviation and of the roller forces over `field` at
        `speed` (m/s), one quadrature for all (docs/model.md §2.4): converged to `rtol`.
        """
    def soil_variance(
        self, speed: float, field: Field, rtol: float = ...
    ) -> SpectralVariance | None:
        """The part of `variance` that the field's soil variability adds (docs/model.md
        §3.8; the surface and the soil are independent inputs, so the parts add), None
        for a field without it.
        """
    @property
    def soil_input(self) -> _F64:
        """The soil variability's generalized force per unit g at O, O₁, W (rows; one
        column per coordinate), N or N·m (docs/model.md §3.8).
        """
    def coefficients(self) -> Coefficients:
        """a, b, c, d of a φ̈ + b φ̇ + c φ = d + inputs (a parallelogram hitch only)."""

@disjoint_base
class Implement:
    """A towed implement: planar rigid-body model of docs/model.md §2."""

    def __new__(cls, **params: Any) -> Self: ...
    @classmethod
    def from_dict(cls, params: dict[str, Any]) -> Self:
        """Builds an implement from a parameter dict (docs/model.md §2.6 names)."""
    @classmethod
    def preset(cls, name: str, carrier: Any = None) -> Self:
        """A documented example implement: `"row-unit"` or `"cultivator"`, optionally on a
        carrier (a preset name such as `"row-crop-tractor"` or a table).
        """
    def to_dict(self) -> dict[str, Any]:
        """The parameters as a dict with the docs/model.md §2.6 names (angles in rad), and a
        `carrier` table (docs/model.md §2.11) when the implement has one.
        """
    def __reduce__(self) -> tuple[Any, tuple[dict[str, Any]]]: ...
    def at_speed(self, speed: float) -> Self:
        """This implement at travel speed `speed` (m/s), an implement of the same class: its
        working body's soil force (`soil_force`, docs/model.md §2.12) is evaluated there,
        so its equilibrium, modes and linear model follow it. Without a `soil_force` the
        speed changes no result.
        """
    @property
    def speed(self) -> float | None:
        """The travel speed bound by `at_speed`, m/s (`None` if not bound)."""
    @property
    def soil_force(self) -> dict[str, Any] | None:
        """The working body's speed- and depth-dependent soil force as its parameter table
        (`None`: p_x and p_z alone, constant).
        """
    @property
    def carrier(self) -> dict[str, float] | None:
        """The carrying vehicle's parameters (docs/model.md §2.11), or `None`."""
    def carrier_modes(self) -> list[Mode]:
        """The carrying vehicle's own modes (heave and pitch on its tyres), slowest first;
        empty without a carrier.
        """
    def tyre_offsets(self) -> tuple[float, float]:
        """X of the carrier's front and rear tyre contact points relative to A, m."""
    def carrier_accelerations(
        self,
        y: Sequence[float],
        yd: Sequence[float],
        heights: Sequence[float],
        rates: Sequence[float],
    ) -> tuple[float, float]:
        """The carrier's accelerations (z̈_c, θ̈_c) at state y = (z_c, θ_c), ẏ over the tyre
        heights and rates (front, rear): docs/model.md §2.11.
        """
    @property
    def hitch(self) -> str:
        """`"pin"` or `"parallelogram"`."""
    @property
    def dof(self) -> int:
        """Number of generalized coordinates."""
    @property
    def set_depth(self) -> float:
        """Set working depth h_W,ref = −Z_W at q = 0, m."""
    def track_offsets(self) -> tuple[float, float, float]:
        """X of O, O1, W relative to A in the reference posture, m."""
    def track_delays(self, speed: float) -> tuple[float, float, float]:
        """Delays τ of O, O1, W behind the front-most point at `speed` (m/s), s."""
    def accelerations(
        self,
        q: Sequence[float],
        qd: Sequence[float],
        heights: Sequence[float] = ...,
        rates: Sequence[float] = ...,
        bilateral: bool = False,
        base: Sequence[float] | None = None,
    ) -> Evaluation:
        """The nonlinear model at one state (docs/model.md §2.3)."""
    def equilibrium(self, heights: Sequence[float] = ...) -> Equilibrium:
        """Static equilibrium for constant soil heights [O, O1, W] (flat soil by default)."""
    def linearize(self) -> LinearModel:
        """The exact linear model about the flat-soil equilibrium (linearised once)."""
    def modes(self) -> list[Mode]:
        """Modes of the linear model, slowest first."""
    def pose(self, q: Sequence[float], heights: Sequence[float] = ...) -> Pose:
        """The positions of the implement's points at coordinates `q` over soil heights
        `heights` [O, O1, W] (flat soil by default), for drawing it to scale.
        """

@final
class Pose:
    """Where the implement's points are at one state (docs/model.md §2.1): X relative to
    the hitch pivot A, Z absolute (0 at the mean soil surface), m.
    """

    @property
    def q(self) -> tuple[float, float]:
        """The coordinates (φ, γ), rad (γ = 0 for a parallelogram hitch)."""
    @property
    def hitch(self) -> tuple[float, float]:
        """The hitch pivot A = (0, h_a), m."""
    @property
    def joint(self) -> tuple[float, float]:
        """The joint B at the end of the hitch link, m."""
    @property
    def centre_of_mass(self) -> tuple[float, float]:
        """The centre of mass E, m."""
    @property
    def tip(self) -> tuple[float, float]:
        """The working-body tip W, m."""
    @property
    def axles(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """The roller axles, front (O) then rear (O1), m."""
    @property
    def radius(self) -> tuple[float, float]:
        """The roller radii, front then rear, m."""
    @property
    def soil(self) -> tuple[float, float, float]:
        """The soil heights under O, O1, W, m."""
    @property
    def contact(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """The soil under each axle, (X_i, ξ_i), m."""
    @property
    def penetration(self) -> tuple[float, float]:
        """Penetrations δ_i = ξ_i − (Z_i − r_i), m (negative: clear of the soil)."""
    @property
    def in_contact(self) -> tuple[bool, bool]:
        """Whether each roller touches the soil (δ_i > 0)."""
    @property
    def depth(self) -> float:
        """The working depth h_W = ξ_W − Z_W, m."""

# ---- profile (docs/model.md §3) ----

DEFAULT_BAND: tuple[float, float]
ISO_CLASSES: list[str]
N0: float

@disjoint_base
class Field:
    """A field surface (docs/model.md §3): an ISO-form spectrum over a band, or a measured
    profile. Low-level: use `tillvib.Field`'s constructors.
    """
    def __new__(
        cls,
        kind: str,
        *,
        iso_class: str | None = None,
        gd0: float | None = None,
        w: float = 2.0,
        band: tuple[float, float] | None = None,
        x: npt.NDArray[np.float64] | None = None,
        z: npt.NDArray[np.float64] | None = None,
        soil: SoilVariability | None = None,
        y: npt.NDArray[np.float64] | None = None,
        track: tuple[float, str | None, int | None, float | None, float | None, float | None]
        | None = None,
    ) -> Field: ...
    @property
    def soil(self) -> SoilVariability | None:
        """The soil variability along the row (docs/model.md §3.8), None for uniform soil."""
    @property
    def kind(self) -> str:
        """ "iso8608", "psd" or "measured"."""
    @property
    def iso_class(self) -> str | None:
        """The ISO class letter of an `iso8608` field, else None."""
    @property
    def gd0(self) -> float | None:
        """G_d(n0) of a spectral field, m^3, else None."""
    @property
    def w(self) -> float | None:
        """The waviness w of a spectral field, else None."""
    @property
    def band(self) -> tuple[float, float]:
        """(n_min, n_max), cycles/m."""
    @property
    def survey_x(self) -> npt.NDArray[np.float64] | None:
        """Surveyed positions of a measured field, m, else None."""
    @property
    def survey_z(self) -> npt.NDArray[np.float64] | None:
        """Surveyed heights of a measured field, m (of a survey across the row, its track
        at y = 0), else None.
        """
    @property
    def _track_spec(self) -> tuple[float, str, tuple[float, float, float] | None, int] | None:
        """..."""
    @property
    def survey_y(self) -> npt.NDArray[np.float64] | None:
        """The lateral positions of a survey's parallel lines, m (None unless a survey
        across the row).
        """
    @property
    def survey_lines(self) -> npt.NDArray[np.float64] | None:
        """The heights of a survey's parallel lines, m, one row per line on survey_x (None
        unless a survey across the row; survey_z is then their track at y = 0).
        """
    def psd_at(self, n: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """One-sided G_d(n), m^3, elementwise over an array of n (cycles/m); 0 outside the band."""
    def variance(self) -> float:
        """∫ G_d dn over the band, m^2."""
    def sampled_autocovariance(self, dx: float, max_lag: int) -> npt.NDArray[np.float64]:
        """The exact autocovariance R(l), l = 0..=max_lag, of the heights this field is
        sampled as at spacing dx (phase-averaged), m²; ParameterError for a measured field.
        """
    def check_sampling(self, length: float, dx: float) -> None:
        """Checks dx against n_max and length against 1/n_min; raises ParameterError."""
    def sample(self, length: float, dx: float, seed: int, run: int = 0) -> npt.NDArray[np.float64]:
        """Heights at x = i*dx covering [0, length] for run `run` of `seed`, made with the
        GIL released; Ctrl-C raises `KeyboardInterrupt` once the profile is done.
        """
    def sample_runs(
        self, length: float, dx: float, seed: int, runs: list[int], threads: int | None = None
    ) -> npt.NDArray[np.float64]:
        """Heights of several runs, one row each, generated in parallel on the engine's
        threads (`threads` of them, default all); identical whatever `threads` is.
        Ctrl-C stops the threads before their next lane group of profiles and raises
        `KeyboardInterrupt`.
        """

    def _sample_tracks(
        self,
        length: float,
        dx: float,
        seed: int,
        run: int,
        positions: list[float],
        coherence: str | None,
        directions: int | None = None,
        omega_p: float | None = None,
        p: float | None = None,
        alpha: float | None = None,
    ) -> npt.NDArray[np.float64]:
        """Heights of run `run` along tracks at lateral positions `positions` (m) of one
        surface across the row: one row per position, the same bits whatever the other
        positions. `coherence` is "identical", "independent", "isotropic", "chrono" (the
        field's ISO class's parameters) or "parametric" with `omega_p`, `p`, `alpha`;
        `directions` random delays per run build it (default 16; see docs/profiles.md).
        """
    def sampled_psd(self, dx: float, n: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """The exact one-sided PSD (m³) of the heights a synthetic field is sampled as at
        spacing `dx`, at spatial frequencies `n` (cycles/m, 0 ≤ n ≤ 1/(2 dx)): the
        synthesis kernel's spectrum, the interpolation's response and the aliasing of
        its images, averaged over the interpolation phase; NaN outside that range. A
        measured field, or a dx that does not resolve the band, is a ParameterError.
        """
    def _coherence_at(
        self,
        coherence: str,
        n: npt.NDArray[np.float64],
        dy: npt.NDArray[np.float64],
        omega_p: float | None = None,
        p: float | None = None,
        alpha: float | None = None,
    ) -> npt.NDArray[np.float64]:
        """The coherence rho(n, dy) of two tracks dy apart (m) at spatial frequency `n`
        (cycles/m) under `coherence` (as in `sample_tracks`), elementwise over arrays.
        """

def roller_envelope(
    heights: npt.NDArray[np.float64], dx: float, radius: float
) -> npt.NDArray[np.float64]:
    """The rigid-roller envelope (docs/model.md §3) of `heights` sampled at `dx`, radius m."""

# ---- soil variability (docs/model.md §3.8) ----

SOIL_NODES_PER_LENGTH: float

@final
class SoilVariability:
    """Soil that varies along the row: a unit-mean lognormal factor of coefficient of
    variation `cv` and exponential correlation length `correlation_length` (m) on the
    working body's soil reaction (vertical force and draft) and, with `rollers`, on each
    roller's contact stiffness (docs/model.md §3.8).
    """
    def __new__(
        cls,
        cv: float,
        correlation_length: float,
        rollers: bool | None = None,
        lateral_correlation_length: float | None = None,
    ) -> SoilVariability: ...
    @property
    def cv(self) -> float:
        """Coefficient of variation of the factor."""
    @property
    def correlation_length(self) -> float:
        """Correlation length L of g, m."""
    @property
    def rollers(self) -> bool:
        """Whether the factor also multiplies the rollers' contact stiffness."""
    @property
    def lateral_correlation_length(self) -> float:
        """The correlation length across the row L_y, m: the correlation length along it
        unless given; 0 for independent tracks, inf for the same soil on every track.
        """
    @property
    def log_variance(self) -> float:
        """s² = ln(1 + CV²), the variance of g = ln f + s²/2."""
    @property
    def spacing(self) -> float:
        """The grid spacing d = L/32 of the process, m."""
    def psd(self, omega: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """The exact two-sided spectrum of the interpolated g at angular wavenumbers
        `omega` (rad/m), any shape.
        """
    def continuous_psd(self, omega: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """The continuous exponential spectrum 2 s² L / (1 + (ωL)²) it tends to."""
    def sample(
        self, seed: int, run: int, dx: float, samples: int, factor: bool | None = None
    ) -> npt.NDArray[np.float64]:
        """The factor f (`factor` true) or g (false) of run `run` of `seed` at X = i·dx,
        i < `samples`: the numbers a simulation's run reads.
        """
    def sample_tracks(
        self,
        seed: int,
        run: int,
        dx: float,
        samples: int,
        positions: Sequence[float],
        factor: bool | None = None,
        modes: int | None = None,
    ) -> npt.NDArray[np.float64]:
        """The factor f (`factor` true) or g (false) of run `run` of `seed` along tracks at
        lateral positions `positions` (m): one row of `samples` values at X = i·dx per
        position, the same bits whatever the other positions; `modes` random lateral
        wavenumbers per run build it (default 16; docs/model.md §3.9).
        """

# ---- engine (docs/model.md §2.5, §2.7) ----

_I64 = npt.NDArray[np.int64]

def round_down_125(x: float) -> float | None:
    """`x` rounded down to 1, 2 or 5 × 10^k (the engine's step series, docs/model.md §4.1),
    or None where `x` is not finite and positive.
    """

def engine_simd() -> dict[str, object]:
    """The SIMD instruction set the engine runs on: its name, runs per group, and the
    widest the CPU supports.
    """

@final
class Statistic:
    """A per-run statistic: its name, unit, and whether it has one value per roller."""

    @property
    def name(self) -> str:
        """The name results are indexed by."""
    @property
    def unit(self) -> str:
        """SI unit ("1" for a fraction, "count" for a count)."""
    @property
    def per_roller(self) -> bool:
        """Two values per run, front and rear roller."""
    @property
    def dtype(self) -> str:
        """ "int64" for a count, else "float64"."""
    @property
    def description(self) -> str:
        """What it is."""

STATISTICS: tuple[Statistic, ...]

@final
class RunStatistics:
    """Per-run statistics as read-only columns, one row per run (two columns for the
    per-roller figures), indexed by the names of `STATISTICS`.
    """

    @property
    def rows(self) -> int:
        """Number of runs (rows)."""
    def keys(self) -> list[str]:
        """The statistics' names, in the order of `STATISTICS`."""
    def __len__(self) -> int: ...
    def __contains__(self, name: str, /) -> bool: ...
    def __getitem__(self, name: str, /) -> _F64 | _I64: ...

@final
class Trace:
    """The time series of one run (every `decimate`-th step), read-only arrays."""

    @property
    def run(self) -> int:
        """The run index."""
    @property
    def t(self) -> _F64:
        """Times, s, shape (N,)."""
    @property
    def q(self) -> _F64:
        """(φ, γ), rad, shape (N, 2)."""
    @property
    def qd(self) -> _F64:
        """Their rates, rad/s, shape (N, 2)."""
    @property
    def depth_deviation(self) -> _F64:
        """Depth deviation Δh, m, shape (N,)."""
    @property
    def roller_force(self) -> _F64:
        """Roller forces (front, rear), N, shape (N, 2)."""
    @property
    def soil(self) -> _F64:
        """Soil heights under O, O1, W at each sample, m, shape (N, 3)."""
    @property
    def surface(self) -> _F64:
        """The run's soil profile ξ, samples `surface_dx` apart, m."""
    @property
    def surface_dx(self) -> float:
        """Spacing of `surface`, m."""
    @property
    def surface_origin(self) -> float:
        """X of the profile's first sample relative to A at t = 0, m (sample i lies at
        X = surface_origin + i·surface_dx − V₀ t).
        """

@final
class Batch:
    """The outputs of a batch, in run order: run indices, statistics, pooled histogram,
    the spectra and the traces asked for.
    """

    @property
    def runs(self) -> _I64:
        """Run indices, int64, in run order."""
    @property
    def statistics(self) -> RunStatistics:
        """Per-run statistics, one row per run."""
    @property
    def histogram_counts(self) -> _I64:
        """Pooled histogram of the counted Δh over `Simulation.histogram_edges()`, int64."""
    @property
    def spectrum_runs(self) -> _I64:
        """The runs whose spectrum was computed, in run order."""
    @property
    def spectra(self) -> _F64:
        """Their one-sided PSD of Δh, m²/Hz, one row each at `Simulation.spectrum_frequencies()`."""
    @property
    def traces(self) -> tuple[Trace, ...]:
        """The traces asked for, in run order."""
    @property
    def log_weights(self) -> _F64:
        """Each run's log likelihood ratio under importance sampling (0 without), float64."""
    @property
    def levels(self) -> _F64:
        """Each run's importance-sampling level β, σ units (0: the plain surface), float64."""
    @property
    def threshold_crossings(self) -> _I64:
        """Per run (rows) and threshold (columns, in the order of the simulation's
        `thresholds`), the counted samples with |Δh| > a, int64; shape (runs, 0) without
        thresholds.
        """

@final
class ControlExpectations:
    """The exact expectations of a run's control statistics — the linear model's run
    statistics over the same heights — under the field's own profile process, and bounds
    on their errors (docs/model.md §4.9).
    """

    @property
    def mean_square(self) -> float:
        """E of the run's counted mean square of the linear Δh, m²."""
    @property
    def exceedance_fraction(self) -> float:
        """E of the counted time fraction |Δh_lin| > tolerance."""
    @property
    def liftoff_fraction(self) -> tuple[float, float]:
        """E of the counted time fraction with a linear roller force not positive (front, rear)."""
    @property
    def mean_square_bound(self) -> float:
        """Bound on |computed − exact| of `mean_square`, m² ."""
    @property
    def fraction_bound(self) -> float:
        """Bound on |computed − exact| of each fraction ."""

@final
class Simulation:
    """A validated simulation set-up (step, warm-up and profile sampling resolved)."""

    def __new__(
        cls,
        implement: Implement,
        field: Field,
        speed: float,
        duration: float,
        *,
        dt: float | None = None,
        model: str = "nonlinear",
        method: str = "rk4",
        warmup: float | None = None,
        tolerance: float = 0.02,
        roller_envelope: bool = False,
        rtol: float = 1e-08,
        threads: int | None = None,
        importance_levels: Sequence[float] | None = None,
        importance_defensive: float = 0.1,
        control: bool = True,
        thresholds: Sequence[float] = ...,
    ) -> Self: ...
    @property
    def importance_sigma(self) -> float | None:
        """σ of the stationary linear Δh that the importance-sampling levels are measured
        in, m (None without importance sampling).
        """
    @property
    def dt(self) -> float:
        """Time step, s."""
    @property
    def warmup(self) -> float:
        """Warm-up on the step grid, s."""
    @property
    def steps(self) -> int:
        """Number of steps per run."""
    @property
    def counted_samples(self) -> int:
        """Samples counted by the statistics per run."""
    @property
    def control(self) -> bool:
        """Whether the runs keep control statistics (nonlinear runs with `control` on)."""
    @property
    def profile_sampling(self) -> tuple[int, float]:
        """Profile samples per run and their spacing, m."""
    def spectrum_frequencies(self) -> _F64:
        """Frequencies of the run spectra, Hz."""
    def control_expectations(self) -> ControlExpectations:
        """The exact expectations of the linear model's run statistics at this set-up (its
        step, start, warm-up and tolerance) under the field's own profile process: the
        known means of a nonlinear run's control statistics and of a linear run's
        statistics (docs/model.md §4.9). Raises ParameterError for a measured field or
        with `roller_envelope`.
        """
    @property
    def thresholds(self) -> list[float]:
        """The depth deviations whose crossings each run counts, m."""
    def histogram_edges(self) -> _F64:
        """Histogram edges of the depth deviation, m."""
    def run(self, seed: int, run: int, decimate: int = 1, spectrum: bool = False) -> Batch:
        """One run: a batch of one, its trace kept if `decimate` > 0, its spectrum if asked.
        Bit-identical to the same run in any batch. Ctrl-C stops it.
        """
    def batch(
        self,
        seed: int,
        runs: Sequence[int],
        record: Sequence[int] = ...,
        decimate: int = 1,
        spectrum_runs: Sequence[int] = ...,
        progress: Callable[[int], object] | None = None,
    ) -> Batch:
        """Runs `runs` on the engine's threads, the GIL released, keeping the traces of
        `record` and the spectra of `spectrum_runs`. `progress(n)` is called from this
        thread with the runs finished since its last call (they add up to `len(runs)`);
        Ctrl-C cancels the workers and raises `KeyboardInterrupt` within a second.
        """
