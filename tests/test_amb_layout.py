"""The AMB spindle's packed layouts (:mod:`vibrogym.plants.amb.layout`) against the arrays
that use them.

Independent references: the magnet law of :func:`vibrogym.plants.amb.magnet.pair_force`
(its own closed form, not the magnet coordinates), the rotor's bearing map ``Tb`` and the
env's attributes; the compiled step's use of the layouts is held to the array-API step by
``tests/test_fast_kernels.py``.
"""

import numpy as np
import pytest

from vibrogym.envs.amb import AMBSpindleCore
from vibrogym.errors import ParameterError
from vibrogym.plants.amb import AMBParams, AMBSimulator, dynamics, pair_force
from vibrogym.plants.amb.layout import (
    AXIS,
    CONSTANTS,
    MAGNET,
    NOISE,
    RIGID_COORDS,
    ROW,
    STATE,
    SUBSTEP,
    AMBLayout,
    ConstantsLayout,
    RowLayout,
)
from vibrogym.plants.amb.params import AXES
from vibrogym.plants.amb.rotor import N_STATES, STATE_NAMES


@pytest.mark.parametrize(
    "layout",
    [
        ROW,
        CONSTANTS,
        SUBSTEP,
        MAGNET,
        NOISE,
        STATE,
        RowLayout.for_pd_order(3),
        ConstantsLayout.for_substeps(4),
    ],
)
def test_blocks_tile_the_packed_axis(layout):
    covered = np.concatenate([np.arange(b.start, b.stop) for b in layout])
    np.testing.assert_array_equal(covered, np.arange(layout.width))


@pytest.mark.parametrize("order,substeps", [(1, 1), (3, 4), (5, 7)])
def test_configuration_blocks_are_last_so_the_fixed_starts_never_move(order, substeps):
    """The compiled step reads the fixed starts from ROW / CONSTANTS: they must hold for
    every PD order and sub-step count."""
    lay = AMBLayout.for_env(order, substeps)
    assert lay.row[:-1] == ROW[:-1] and lay.row.pd.start == ROW.pd.start
    assert lay.row.pd.width == len(AXES) * order and lay.row.width == ROW.width + 4 * order
    assert lay.constants[:-1] == CONSTANTS[:-1] and lay.constants.mid.width == substeps


def test_layout_errors_name_the_field():
    with pytest.raises(ParameterError, match="sensor"):
        NOISE.pack(force=np.zeros(4))
    with pytest.raises(ParameterError, match="NoiseColumns.force has 3 values"):
        NOISE.pack(sensor=np.zeros(4), force=np.zeros(3))
    with pytest.raises(ParameterError, match="RowLayout.pd width = -4"):
        RowLayout.for_pd_order(-1)


def test_named_indices_match_the_plant_names():
    assert [AXES[i] for i in AXIS] == list(AXIS._fields)
    assert [STATE_NAMES[j] for j in RIGID_COORDS] == ["x_c", "beta_x", "y_c", "beta_y"]
    assert STATE.width == N_STATES and STATE_NAMES[STATE.current.start] == "i_x_left"
    assert SUBSTEP.state.start == 0  # P's rows (state indices) read z's state block


def test_simulator_views_are_the_row_blocks():
    sim = AMBSimulator(AMBParams(), 3, extra_columns=5)
    assert sim.packed.shape == (3, ROW.simulator_width + 5)
    sim.reset([0, 1, 2], speed_rpm=6000.0, unbalance_kg_m=2e-6, phase=0.3)
    row = sim.packed
    np.testing.assert_array_equal(row[:, ROW.state.cols], sim.state)
    np.testing.assert_array_equal(row[:, ROW.theta.start], 0.3)
    np.testing.assert_allclose(row[:, ROW.omega.start], 6000.0 * 2 * np.pi / 60, rtol=1e-15)
    np.testing.assert_allclose(row[:, ROW.unb_amp.start], 2e-6 * sim.omega**2, rtol=1e-15)
    assert np.shares_memory(sim.unb_amp, row)
    sim.touchdown = np.array([False, True, False])
    np.testing.assert_array_equal(row[:, ROW.touchdown.start], [0.0, 1.0, 0.0])


def test_magnet_coordinates_give_the_exact_pair_force():
    """``P' s`` laid out as MAGNET, through :func:`dynamics.pair_residual`, equals the
    closed-form pair force minus its linearisation at random states."""
    p = AMBParams()
    sim = AMBSimulator(p, 1)
    rng = np.random.default_rng(4)
    s = (
        sim.s_eq
        + rng.normal(0.0, 1.0, (7, N_STATES))
        * np.r_[np.full(6, 3e-5), np.full(6, 1e-3), np.full(4, 0.1)]
    )
    t = sim._PT @ s.T
    x_b = s[:, STATE.position.cols] @ sim.Tb.T
    i = s[:, STATE.current.cols]
    np.testing.assert_allclose(t[MAGNET.x_pos.cols].T, x_b, rtol=1e-13, atol=1e-20)
    np.testing.assert_allclose(t[MAGNET.x_neg.cols].T, -x_b, rtol=1e-13, atol=1e-20)
    np.testing.assert_allclose(t[MAGNET.i_pos.cols].T, np.sqrt(p.force_constant) * i, rtol=1e-13)
    lin = p.current_gain * i + sim._kx * x_b
    got = dynamics.magnet_residual(t, sim.magnet).T
    want = pair_force(i, x_b, p.force_constant, p.bias_current, p.air_gap) - lin
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9 * np.abs(want).max())


def test_kernel_constants_by_name():
    core = AMBSpindleCore(2, scenario="unbalance", force_noise_n=0.1, internal_controller=True)
    core.reset_copies(np.arange(2), [np.random.default_rng(i) for i in range(2)], None)
    c, C = core._kernel_constants(), core.layout.constants
    assert c.size == C.width
    assert c[C.dt.start] == core.dt and c[C.force_noise.start] == 0.1
    assert c[C.has_unbalance.start] == 1.0 and c[C.has_pd.start] == 1.0
    assert int(c[C.pd_order.start]) == core.pd.order
    np.testing.assert_array_equal(c[C.mid.cols], core.sim._mid)
    np.testing.assert_array_equal(c[C.i_eq.cols], core.i_eq)
    np.testing.assert_array_equal(c[C.qd.cols], np.diag(core.Q))
    assert core.sim.packed.shape[1] == core.layout.row.width
