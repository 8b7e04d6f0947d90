"""Packed layouts of the AMB spindle's arrays: every index into them, named once.

Several arrays of the AMB spindle put many signals side by side, so that one operand (one
compiled call, one matrix product) carries them all. Which entries hold what is written
here and nowhere else; the code that fills or reads them names the blocks:

* :class:`RowLayout`: the **per-copy row** (:attr:`~.simulate.AMBSimulator.packed`, the
  state of the compiled step :func:`vibrogym.envs.amb_kernel.amb_step`): the simulator's
  state, magnet residual, unbalance and touchdown flag, then the env's measurement, held
  force, command, saturation flags, noise level and PD states;
* :class:`ConstantsLayout`: the compiled step's **constants** vector (magnet, limits,
  reward weights, sub-step midpoints);
* :class:`SubstepInput`: the ETD2 **sub-step input** ``z`` that the propagator rows ``Mz``
  multiply (:func:`~.dynamics.advance`, :meth:`~.simulate.AMBSimulator._propagators`), and
  :class:`PropagatorInputs`, the held-input columns of the exponential it comes from;
* :class:`MagnetCoordinates`: ``t = P' s``, the **magnet coordinates** from which the exact
  pair forces follow (:func:`~.dynamics.magnet_residual`);
* :class:`NoiseColumns`: the standard normals of one step; :class:`StateLayout`: the
  16-state vector (:data:`~.rotor.STATE_NAMES`); :data:`AXIS`: the bearing axes
  (:data:`~.params.AXES`) and :data:`RIGID_COORDS`, the rigid-body coordinates.

Users: the simulator (:mod:`.simulate`), the array-API step (:mod:`.dynamics`), the env
(:mod:`vibrogym.envs.amb`), its compiled step (:mod:`vibrogym.envs.amb_kernel`), the
functional API and the torch env (:mod:`vibrogym.envs.amb_functional`,
:mod:`vibrogym.envs.amb_torch`).

Why named tuples, not frozen dataclasses: numba reads a module-level named tuple as a
compile-time constant (``ROW.theta.start`` compiles to the literal offset), and it cannot
read a dataclass; the compiled step therefore names the same blocks as the numpy code. A
block whose width depends on the configuration (the PD states, ``4 o`` columns; the
sub-step midpoints, one per sub-step) is the last of its layout, so every other start is
the same for every configuration: the module-level instances :data:`ROW` and
:data:`CONSTANTS` (those blocks at width 0) hold them for the compiled step, and
:meth:`AMBLayout.for_env` gives one configuration's layouts with the true widths.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from vibrogym.errors import ParameterError
from vibrogym.plants.amb.params import AXES
from vibrogym.plants.amb.rotor import N_POS, N_STATES, STATE_NAMES

#: Number of bearing axes (magnet pairs, gap sensors, coil currents): 4.
N_AXES = len(AXES)


class Block(NamedTuple):
    """``width`` consecutive entries of a packed axis from index ``start``."""

    start: int
    width: int

    @property
    def stop(self) -> int:
        """One past the last index."""
        return self.start + self.width

    @property
    def cols(self) -> slice:
        """The block as a slice (indexing with it gives a view)."""
        return slice(self.start, self.stop)


def lay_out(layout: type, **widths: int) -> Any:
    """The ``layout`` (a :func:`packed_layout` named tuple class) whose blocks have
    ``widths`` (one keyword per field), end to end.

    Typed ``Any``: :func:`packed_layout` adds the layouts' shared methods (``width``,
    ``concat``, ``pack``) at run time, which a type checker cannot see.
    """
    names = layout._fields  # type: ignore[attr-defined]  # a named tuple class
    if set(widths) != set(names):
        raise ParameterError(
            f"{layout.__name__} needs the widths of {list(names)}, got {sorted(widths)}"
        )
    start, blocks = 0, []
    for name in names:
        width = int(widths[name])
        if width < 0:
            raise ParameterError(f"{layout.__name__}.{name} width = {width} must be >= 0")
        blocks.append(Block(start, width))
        start += width
    return layout(*blocks)


class _Packed:
    """The methods every layout below shares (its fields are :class:`Block` s laid end to
    end in field order). ``typing.NamedTuple`` takes no mixin base, so :func:`packed_layout`
    copies them onto each layout class."""

    if TYPE_CHECKING:  # what the named tuples it is copied onto provide
        _fields: tuple[str, ...]

        def __getitem__(self, index: int) -> Block: ...

        def __iter__(self) -> Iterator[Block]: ...

    @property
    def width(self) -> int:
        """Length of the packed axis (the last block's stop)."""
        return self[-1].stop

    def concat(self, xp, **parts):
        """The ``parts`` (one per block, each ``(width, ...)``) joined along axis 0 in the
        layout's order by ``xp.concat`` (numpy or torch through array-api-compat)."""
        return xp.concat([parts[name] for name in self._fields], axis=0)

    def pack(self, **values) -> np.ndarray:
        """A float64 vector of :attr:`width` with each block filled from ``values`` (one
        keyword per field, a scalar or an array of the block's width)."""
        if set(values) != set(self._fields):
            raise ParameterError(
                f"{type(self).__name__}.pack needs {list(self._fields)}, got {sorted(values)}"
            )
        out = np.empty(self.width)
        for name, block in zip(self._fields, self):
            v = np.ravel(np.asarray(values[name], dtype=float))
            if v.size != block.width:
                raise ParameterError(
                    f"{type(self).__name__}.{name} has {v.size} values, the layout {block.width}"
                )
            out[block.cols] = v
        return out


def packed_layout(cls):
    """Class decorator: the named tuple ``cls`` gets :class:`_Packed`'s methods."""
    for name in ("width", "concat", "pack"):
        setattr(cls, name, _Packed.__dict__[name])
    return cls


@packed_layout
class StateLayout(NamedTuple):
    """The 16-state vector ``s`` of :mod:`.rotor` (:data:`~.rotor.STATE_NAMES`)."""

    position: Block  # (6) q = [x_c (m), beta_x (rad), q_x (m), y_c, beta_y, q_y]
    velocity: Block  # (6) q' (m/s, rad/s)
    current: Block  # (4) coil control currents i (A), axis order AXES


@packed_layout
class RowLayout(NamedTuple):
    """Columns of the packed per-copy row (:attr:`AMBSimulator.packed`, one row per copy).

    The simulator's part (:class:`~.simulate.AMBSimulator` fills it; ``simulator_width``
    columns) comes first, the env's part (:class:`~vibrogym.envs.amb.AMBSpindleCore`) after
    it, the PD states last (their width depends on the PD's order ``o``).
    """

    state: Block  # (16) simulation state s (StateLayout; m, rad, m/s, rad/s, A)
    r_prev: Block  # (4) N, magnet residual F - k_i i - K_x x of the last sub-step, per axis
    theta: Block  # (1) rad, unbalance angle at the start of the coming control period
    omega: Block  # (1) rad/s, rotation speed
    unb_amp: Block  # (1) N, unbalance force amplitude U Omega^2
    touchdown: Block  # (1) 0/1, touched down (the copy is frozen until its reset)
    y_meas: Block  # (4) m, last measured gaps (the PD's input)
    force: Block  # (4) N, external bearing forces held over the control period
    command: Block  # (4) A, current command about the weight current of the last step
    y_true: Block  # (4) m, noise-free gaps after the last step
    saturated: Block  # (4) 0/1, amplifier saturation flags of the last step
    std: Block  # (1) m, sensor noise standard deviation of the copy's scenario
    pd: Block  # (4 o) the internal PD's states, o per axis, axis after axis

    @classmethod
    def for_pd_order(cls, order: int) -> RowLayout:
        """The row with ``order`` PD states per axis (0: the fixed blocks only)."""
        return lay_out(
            cls,
            state=N_STATES,
            r_prev=N_AXES,
            theta=1,
            omega=1,
            unb_amp=1,
            touchdown=1,
            y_meas=N_AXES,
            force=N_AXES,
            command=N_AXES,
            y_true=N_AXES,
            saturated=N_AXES,
            std=1,
            pd=N_AXES * order,
        )

    @property
    def simulator_width(self) -> int:
        """Columns of the simulator's part (its blocks come first, ``touchdown`` last)."""
        return self.touchdown.stop


@packed_layout
class ConstantsLayout(NamedTuple):
    """The compiled step's constants vector (float64; counts and flags as floats)."""

    num0: Block  # (1) sqrt(N) m, sqrt(k) i0 of the exact magnet law (dynamics.Magnet)
    g0: Block  # (1) m, nominal air gap
    limit: Block  # (1) A, amplifier current limit
    clear2: Block  # (1) m^2, squared touchdown clearance
    dt: Block  # (1) s, control period
    touchdown_penalty: Block  # (1) reward penalty on the step that touches down
    reward_scale: Block  # (1) s, factor of the quadratic cost in the reward
    force_noise: Block  # (1) N, process-force standard deviation per axis and step
    substeps: Block  # (1) sub-steps per control period (a count)
    has_pd: Block  # (1) 0/1, the internal PD runs
    has_unbalance: Block  # (1) 0/1, some copy has an unbalance force
    pd_order: Block  # (1) PD states per axis, o (a count; 1 without the PD)
    i_eq: Block  # (4) A, weight (equilibrium) currents
    action_scale: Block  # (4) A per unit action
    qd: Block  # (4) 1/m^2, gap weights of the cost
    rd: Block  # (4) 1/A^2, command weights of the cost
    mid: Block  # (substeps) s, sub-step midpoints within the control period

    @classmethod
    def for_substeps(cls, substeps: int) -> ConstantsLayout:
        """The constants of ``substeps`` sub-steps per control period (0: fixed blocks)."""
        return lay_out(
            cls,
            num0=1,
            g0=1,
            limit=1,
            clear2=1,
            dt=1,
            touchdown_penalty=1,
            reward_scale=1,
            force_noise=1,
            substeps=1,
            has_pd=1,
            has_unbalance=1,
            pd_order=1,
            i_eq=N_AXES,
            action_scale=N_AXES,
            qd=N_AXES,
            rd=N_AXES,
            mid=substeps,
        )


@packed_layout
class SubstepInput(NamedTuple):
    """Rows of the ETD2 sub-step input ``z`` (feature-major, ``(width, n)``): the next state
    is ``Mz' z + Gu' i_cmd + g`` (:mod:`.simulate`)."""

    state: Block  # (16) the state at the start of the sub-step
    force: Block  # (4) N, magnet residual + external force per bearing axis (held)
    unbalance: Block  # (2) N, unbalance force x then y at the sub-step midpoint
    residual_step: Block  # (4) N, residual increment over the last sub-step (ETD2 slope)


@packed_layout
class PropagatorInputs(NamedTuple):
    """Input columns of the held-input map ``G`` of the sub-step exponential
    (:meth:`~.simulate.AMBSimulator._propagators`)."""

    command: Block  # (4) A, current commands (-> Gu)
    force: Block  # (4) N, bearing forces (-> the force rows of Mz)
    unbalance: Block  # (2) N, unbalance force x, y (-> the unbalance rows of Mz)
    gravity: Block  # (1) the weight, unit input (-> g)


@packed_layout
class MagnetCoordinates(NamedTuple):
    """Rows of ``t = P' s`` (feature-major): the pair force of axis ``a`` is
    ``q_+^2 - q_-^2`` with ``q_+- = (sqrt(k) i0 + i_pos|neg[a]) / (g0 - x_pos|neg[a])``."""

    i_pos: Block  # (4) sqrt(N) m, sqrt(k) i: the current of the magnet on the + side
    i_neg: Block  # (4) sqrt(N) m, -sqrt(k) i: the opposing magnet
    x_pos: Block  # (4) m, x_b: rotor displacement at the bearing axis (gap g0 - x_b)
    x_neg: Block  # (4) m, -x_b (gap g0 + x_b)
    linear: Block  # (4) N, the linearised force k_i i + K_x x_b


@packed_layout
class NoiseColumns(NamedTuple):
    """Columns of one step's standard normals (``(n, w)``, ``w`` = 0, 4 or 8)."""

    sensor: Block  # (4) gap sensor noise, times the copy's std (m)
    force: Block  # (4) process force per bearing axis, times force_noise_n (N)


class BearingAxes(NamedTuple):
    """Index of each bearing axis in every per-axis block (:data:`~.params.AXES`)."""

    x_left: int
    x_right: int
    y_left: int
    y_right: int


#: Index of each bearing axis (``AXIS.y_left`` ...), in the order of :data:`~.params.AXES`.
AXIS = BearingAxes(**{name: AXES.index(name) for name in BearingAxes._fields})
STATE = lay_out(StateLayout, position=N_POS, velocity=N_POS, current=N_STATES - 2 * N_POS)
#: The fixed blocks of every :class:`RowLayout` (the PD block at width 0).
ROW = RowLayout.for_pd_order(0)
#: The fixed blocks of every :class:`ConstantsLayout` (the midpoints at width 0).
CONSTANTS = ConstantsLayout.for_substeps(0)
SUBSTEP = lay_out(SubstepInput, state=N_STATES, force=N_AXES, unbalance=2, residual_step=N_AXES)
PROPAGATOR_INPUTS = lay_out(
    PropagatorInputs,
    command=N_AXES,
    force=SUBSTEP.force.width,
    unbalance=SUBSTEP.unbalance.width,
    gravity=1,
)
MAGNET = lay_out(
    MagnetCoordinates, i_pos=N_AXES, i_neg=N_AXES, x_pos=N_AXES, x_neg=N_AXES, linear=N_AXES
)
NOISE = lay_out(NoiseColumns, sensor=N_AXES, force=N_AXES)
#: State indices of the rigid-body coordinates that a start offset at the bearings moves:
#: translation and tilt of both planes (``x_c, beta_x, y_c, beta_y``).
RIGID_COORDS = tuple(STATE_NAMES.index(name) for name in ("x_c", "beta_x", "y_c", "beta_y"))


class AMBLayout(NamedTuple):
    """The packed layouts of one env configuration (:class:`~vibrogym.envs.amb.AMBSpindleCore`):
    the row and constants with their configuration-dependent widths; the other layouts are
    the same for every configuration (the module constants)."""

    pd_order: int  # PD states per axis, o (1 without the internal PD: its block stays unused)
    substeps: int  # sub-steps per control period
    row: RowLayout
    constants: ConstantsLayout

    @classmethod
    def for_env(cls, pd_order: int, substeps: int) -> AMBLayout:
        """The layouts of an env with PD order ``pd_order`` and ``substeps`` sub-steps."""
        return cls(
            int(pd_order),
            int(substeps),
            RowLayout.for_pd_order(pd_order),
            ConstantsLayout.for_substeps(substeps),
        )


__all__ = [
    "AXIS",
    "AMBLayout",
    "Block",
    "CONSTANTS",
    "ConstantsLayout",
    "MAGNET",
    "MagnetCoordinates",
    "NOISE",
    "NoiseColumns",
    "N_AXES",
    "PROPAGATOR_INPUTS",
    "PropagatorInputs",
    "RIGID_COORDS",
    "ROW",
    "RowLayout",
    "STATE",
    "StateLayout",
    "SUBSTEP",
    "SubstepInput",
]
