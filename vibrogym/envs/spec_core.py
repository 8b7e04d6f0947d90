"""The one core of the linear envs: a :class:`~vibrogym.envs.linear_spec.LinearPlantSpec` run
on :class:`~vibrogym.envs.stacked.StackedLinearCore`.

An env module declares ``SPEC`` and binds it in three short classes (the names the
registry, pickling and ``tests/test_catalog.py`` find in the env module)::

    class TwoMassCore(LinearSpecCore):
        spec = SPEC

    class TwoMassEnv(CoreEnv):
        core_class = TwoMassCore

    class TwoMassVectorEnv(CoreVectorEnv):
        core_class = TwoMassCore

Per copy the core keeps the plant parameter values (``param_values`` (n, P), in the spec's
``parameters`` order), the model it runs (``model_id``, an index into its bank of
:class:`~vibrogym.envs.linear_spec.ModelEntry`), the sensor noise level and the event
schedule: the excitation (:class:`~vibrogym.envs.excitation.ForceExcitation`) and the
parameter changes of the spec's ``changes`` key (table ``"parameter_change"``: a change at
time ``t`` acts at the end of the step that starts at ``round(t / dt) - 1``, where the
spec's ``carry_state`` maps the state to the new model and the outputs are recomputed).
Models are discretized once per process and parameter set (a bounded cache shared by all
cores of a spec and its model options): building one can take milliseconds (finite
elements, modal analysis, matrix exponential), which dominated ``gym.make`` and vector envs
of many copies.

``info`` keys: ``time`` (s), one per plant parameter (its true value), ``excitation_force``
(N, over the step just taken), the spec's ``info`` signals, ``saturated`` (from the
adapters) and ``state`` with ``expose_state=True``.
"""

from __future__ import annotations

import inspect
from typing import ClassVar

import numpy as np
from gymnasium import spaces

from vibrogym.envs.contracts import EvaluationHints
from vibrogym.envs.excitation import grow_columns
from vibrogym.envs.functional import stacked_matrix
from vibrogym.envs.linear_spec import LinearPlantSpec, ModelEntry
from vibrogym.envs.observation import stationary_std
from vibrogym.envs.rendering import figure_to_rgb, new_figure
from vibrogym.envs.scenario import merge_scenario, parse_excitation, timed_events
from vibrogym.envs.stacked import StackedLinearCore
from vibrogym.errors import ShapeError, check_keys, check_range

__all__ = ["LinearSpecCore"]

#: The process-wide model cache: (spec, model options, dt, parameter key) -> ModelEntry.
_SHARED: dict[tuple, ModelEntry] = {}
_SHARED_MAX = 4096
#: The schedule table of the parameter changes.
_CHANGES = "parameter_change"


def _key(values) -> tuple:
    """A parameter set's bank key: the values to 12 significant digits (a scenario's 0.01 and
    a sampler's 0.010000000000000002 share one model)."""
    return tuple(float(f"{float(v):.12g}") for v in values)


class LinearSpecCore(StackedLinearCore):
    """Batched physics and task of the linear env declared by the class attribute ``spec``
    (see the module docstring); the hot path is :meth:`StackedLinearCore.step`."""

    spec: ClassVar[LinearPlantSpec]

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        spec = cls.__dict__.get("spec")
        if spec is not None:
            cls.config_class = spec.config_class
            cls.render_fps = spec.render_fps

    def __init__(self, num_envs: int, **config):
        spec = self.spec
        c = self.config = spec.config_class.from_kwargs(**config)
        self.dt = 1.0 / c.control_rate_hz
        self.episode_steps = int(round(c.episode_length_s / self.dt))
        self.episode_length = self.episode_steps * self.dt
        self.sensor_noise_std = c.sensor_noise_std
        self.obs_window = c.obs_window
        self.expose_state = c.expose_state
        weights = spec.reward(c)
        self.Q, self.R, self.cost_rows = weights.Q, weights.R, weights.rows
        self.reward_scale = self.dt
        self.action_scale = np.array(spec.actuator_limit, dtype=float)
        self._names = tuple(p.name for p in spec.parameters)
        self._changeable = [self._names.index(p.name) for p in spec.changeable]
        self.default_scenario = self._resolve(
            c.scenario if isinstance(c.scenario, dict) else {"name": c.scenario}
        )
        self.bank: list[ModelEntry] = []  # the models met, indexed by model_id
        self.models: list = []  # their stacked matrices (what the hot path indexes)
        self._bank_keys: dict[tuple, int] = {}
        nominal = tuple(getattr(c, name) for name in self._names)
        first = self.bank[self._model_index(nominal)]  # model 0: the nominal one
        nx, m, q, p = first.AdT.shape[0], first.BdT.shape[0], first.CT.shape[1], spec.measured
        if m != self.action_scale.size or first.EdT.shape[0] != 1 or not 0 < p <= q:
            raise ShapeError(
                f"{spec.env}: the model has {m} inputs, {first.EdT.shape[0]} "
                f"disturbances and {q} outputs; the spec declares "
                f"{self.action_scale.size} actuators, one excitation force and "
                f"{p} measured outputs"
            )
        n = int(num_envs)
        self.noise_dim = p + 1  # sensor noises, random-force innovation
        self.single_action_space = spaces.Box(-1.0, 1.0, (m,), np.float32)
        self.model_id = np.zeros(n, dtype=np.intp)
        self.param_values = np.tile(np.array(nominal, dtype=float), (n, 1))
        self.noise_std = np.zeros((n, 1))
        self.change_values = np.zeros((n, 0, len(self._changeable)))
        self._info_cache: dict[int, tuple] = {}
        w = np.zeros(q + m)
        w[list(self.cost_rows)] = -self.reward_scale * np.diag(self.Q)
        w[q:] = -self.reward_scale * np.diag(self.R)
        self._init_stacked(n, nx, m, q, p, w, self.obs_window, c.dtype, c.obs_actions)
        self._init_observation(
            c.observation,
            np.array(spec.sensor_scale, dtype=float),
            stationary_std(first.AdT.T, first.EdT.T, self.design_noise()["disturbance_std"]),
        )
        self._signals = [(s.key, s.source, s.index, self._row_index(s)) for s in spec.info]
        self._regroup()

    def _row_index(self, signal):
        """Where ``signal`` lies in :meth:`_row`'s ``[y, u]`` (an int or a slice)."""
        offset = 0 if signal.source == "y" else self.q
        idx = signal.index
        if isinstance(idx, slice):
            start, stop, step = idx.indices(self.q if signal.source == "y" else self.m)
            return slice(offset + start, offset + stop, step)
        return offset + int(idx)

    # -- the model bank --------------------------------------------------------------------
    def _build(self, values) -> ModelEntry:
        """The model at parameter ``values`` (through the process-wide cache)."""
        spec, c = self.spec, self.config
        key = (spec, tuple(getattr(c, f) for f in spec.model_options), self.dt, _key(values))
        entry = _SHARED.get(key)
        if entry is None:
            named = dict(zip(self._names, values))
            model = spec.model(c, named)
            d = model.discretize(self.dt)
            mats = [a.T.copy() for a in (d.Ad, d.Bd, d.Ed, d.C, d.D, d.F)]
            for a in mats:
                a.flags.writeable = False
            AdT, BdT, EdT, CT, DT, FT = mats
            entry = ModelEntry(
                tuple(values),
                model,
                AdT,
                BdT,
                EdT,
                CT,
                DT,
                FT,
                stacked_matrix(AdT, BdT, EdT, CT, DT, FT, self.action_scale),
                None if spec.model_data is None else spec.model_data(c, named),
            )
            if len(_SHARED) >= _SHARED_MAX:
                _SHARED.pop(next(iter(_SHARED)))
            _SHARED[key] = entry
        return entry

    def _model_index(self, values) -> int:
        """The bank index of the model at parameter ``values`` (built on first use)."""
        key = _key(values)
        if key not in self._bank_keys:
            entry = self._build(values)
            self._bank_keys[key] = len(self.bank)
            self.bank.append(entry)
            self.models.append(entry.stacked)
        return self._bank_keys[key]

    def entry(self, i: int) -> ModelEntry:
        """The model copy ``i`` runs now."""
        return self.bank[self.model_id[i]]

    # -- scenarios -------------------------------------------------------------------------
    def _resolve(self, options: dict | None) -> tuple:
        """The validated scenario: ``(parameter values, sensor noise, excitation, changes)``
        with ``changes`` a sorted list of ``(time s, values of the changeable parameters)``."""
        spec, noise = self.spec, self.spec.noise
        defaults = {name: getattr(self.config, name) for name in self._names}
        defaults.update(
            {
                "excitation": spec.scenarios[spec.base_scenario]["excitation"],
                noise.scenario_key: self.sensor_noise_std,
            }
        )
        if spec.changes:
            defaults[spec.changes] = []
        s = merge_scenario(defaults, spec.scenarios, options, spec.scenario_keys)
        values = tuple(
            check_range(f"scenario.{p.name}", s[p.name], p.low, p.high, p.unit)
            for p in spec.parameters
        )
        level = check_range(
            f"scenario.{noise.scenario_key}", s[noise.scenario_key], 0.0, noise.high, noise.unit
        )
        excitation = parse_excitation(s["excitation"], self.episode_length, spec.max_amplitude)
        changes = []
        if spec.changes:
            movable = spec.changeable
            example = (
                "{" + ", ".join(["'time': s", *(f"'{p.name}': {p.unit}" for p in movable)]) + "}"
            )
            for where, ch in timed_events(
                spec.changes, s[spec.changes], {"time", *(p.name for p in movable)}, example
            ):
                time = check_range(
                    f"{where}.time", ch.get("time"), self.dt, self.episode_length, "s"
                )
                changes.append(
                    (
                        time,
                        tuple(
                            check_range(f"{where}.{p.name}", ch.get(p.name), p.low, p.high, p.unit)
                            for p in movable
                        ),
                    )
                )
        return values, level, excitation, sorted(changes)

    def reset_copies(self, idx, rngs, options):
        values, level, exc, changes = (
            self.default_scenario if options is None else self._resolve(options)
        )
        mid = self._model_index(values)
        self.model_id[idx] = mid
        self.param_values[idx] = values
        self.noise_std[idx] = level
        self.excitation.reset(idx, exc)
        if self.spec.changes:
            self.schedule.set(_CHANGES, idx, [int(round(t / self.dt)) - 1 for t, _ in changes])
            self.change_values = grow_columns(self.change_values, len(changes), 0.0)
            for j, (_, new) in enumerate(changes):
                self.change_values[idx, j] = new
        entry = self.bank[mid]
        x0 = self._initial_state(entry, exc.initial_deflection)
        self._info_cache.clear()
        self._start(idx, x0, x0 @ entry.CT)

    def _initial_state(self, entry: ModelEntry, deflection: float) -> np.ndarray:
        """The spec's ``initial_state``, or the relaxed static state under the excitation
        force, scaled so that output ``deflection_output`` is ``deflection``."""
        if self.spec.initial_state is not None:
            return self.spec.initial_state(self.config, entry, deflection)
        m = entry.continuous
        x_static = -np.linalg.solve(m.A, m.E[:, 0])
        return x_static * (deflection / (x_static @ entry.CT[:, self.spec.deflection_output]))

    @property
    def change_step(self) -> np.ndarray:
        """``(n, e)`` steps at whose end the parameters change (``-1``: none)."""
        t = self.schedule.table(_CHANGES)
        return np.where(t >= 0, t + 1, -1)

    def _carry(self, old: ModelEntry, new: ModelEntry, x: np.ndarray) -> np.ndarray:
        """Map one copy's state ``x`` in place from model ``old`` to ``new``; the map applied."""
        if self.spec.carry_state is None:
            return np.eye(self.nx)
        return self.spec.carry_state(self.config, old, new, x)

    def _on_event(self):
        """Apply the parameter changes due now: carry the state to the new model and
        recompute the outputs; returns the maps applied (:meth:`StackedLinearCore._on_event`)."""
        if not self.spec.changes:
            return None
        hit = self.schedule.due(_CHANGES, self.k - 1)
        if not hit.any():
            return None
        x, y, u, f = self.x, self.y_true, self.input, self.force
        maps: dict[str, list] = {"cols": [], "S": [], "C": [], "D": [], "F": []}
        for i, j in zip(*np.nonzero(hit)):  # only at change events, a few copies at a time
            values = self.param_values[i].copy()
            values[self._changeable] = self.change_values[i, j]
            mid = self._model_index(tuple(values))
            new = self.bank[mid]
            S = self._carry(self.bank[self.model_id[i]], new, x[i])
            y[i] = x[i] @ new.CT + u[i] @ new.DT + f[i] * new.FT[0]
            self.model_id[i] = mid
            self.param_values[i] = values
            for key, value in zip(
                ("cols", "S", "C", "D", "F"), (i, S, new.CT.T, new.DT.T, new.FT[0])
            ):
                maps[key].append(value)
        self._info_cache.clear()
        self._regroup()
        return {k: np.array(v) for k, v in maps.items()}

    def discrete_matrices(self, model: int) -> dict:
        """See :meth:`StackedLinearCore.discrete_matrices` (read-only views)."""
        e = self.bank[model]
        return {"Ad": e.AdT.T, "Bd": e.BdT.T, "Ed": e.EdT.T, "C": e.CT.T, "D": e.DT.T, "F": e.FT.T}

    # -- info and rendering ----------------------------------------------------------------
    def _info_from(self, x, y, u, f, time, copy):
        out = {"time": time}
        for j, name in enumerate(self._names):
            out[name] = copy(self.param_values[:, j])
        out["excitation_force"] = copy(f)
        for key, source, index, _ in self._signals:
            out[key] = copy((y if source == "y" else u)[:, index])
        if self.expose_state:
            out["state"] = copy(x)
        return out

    def info_copy(self, i):
        """:meth:`info` of copy ``i`` alone, without building the batch arrays (single env);
        the parameter entries (numpy scalars, immutable) are cached between events."""
        static = self._info_cache.get(i)
        if static is None:
            static = self._info_cache[i] = tuple(self.param_values[i])
        row = self._row(i)  # [y (q), u (m)], a new array
        time, force = self._time_force(i)
        out = {"time": time, **dict(zip(self._names, static)), "excitation_force": force}
        for key, _, _, r in self._signals:
            out[key] = row[r]
        if self.expose_state:
            out["state"] = self.x[i].copy()
        return out

    def render_copy(self, i):
        """The spec's ``render``, or bars of copy ``i``'s noise-free outputs (in their declared
        scales) and commands (in units of their limits)."""
        if self.spec.render is not None:
            return self.spec.render(self, i)
        fig = new_figure(480, 320)
        ax = fig.add_axes([0.12, 0.15, 0.83, 0.72])
        p, m = self.p, self.m
        ax.bar(np.arange(p), self.y_true[i, :p] / self.obs_map.sensor_scale, color="tab:blue")
        ax.bar(np.arange(p, p + m), self.input[i] / self.action_scale, color="tab:red")
        ax.set_xticks(
            np.arange(p + m), [*(f"y{k + 1}" for k in range(p)), *self.spec.scoring.command_names]
        )
        ax.set_ylim(-2, 2)
        ax.set_title(f"{self.spec.env}   t = {self.k[i] * self.dt:5.2f} s", fontsize=10)
        return figure_to_rgb(fig)

    # -- design interface --------------------------------------------------------------------
    def design_model(self, **options):
        """The spec's published design model (its keywords: :meth:`design_options`)."""
        return self.spec.design_model(self.config, **options)

    def design_options(self) -> dict:
        """The keywords of the spec's ``design_model`` after the config, with defaults."""
        params = list(inspect.signature(self.spec.design_model).parameters.values())[1:]
        return {
            p.name: p.default for p in params if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)
        }

    def performance_model(self, **options):
        """The spec's ``performance_model`` (None: the reward weighs the measured outputs)."""
        if self.spec.performance_model is None:
            return None
        return self.spec.performance_model(self.config, **options)

    def cost_weights(self):
        """``(Q, R)`` of the reward (see :class:`~vibrogym.envs.linear_spec.RewardWeights`)."""
        return self.Q.copy(), self.R.copy()

    def design_weights(self):
        """``(Q, design_control_weight R)`` (see the env's documentation of the factor)."""
        return self.Q.copy(), self.spec.design_control_weight * self.R

    def design_noise(self) -> dict:
        """The spec's design noise levels (new arrays; see :class:`~vibrogym.envs.linear_spec.NoiseSpec`)."""
        noise = self.spec.noise
        return {
            "disturbance_std": np.array(noise.design_disturbance_std, dtype=float),
            "sensor_std": np.array(noise.design_sensor_std, dtype=float),
        }

    def design_parameters(self) -> dict:
        """The spec's ``design_parameters(config)`` (none by default)."""
        if self.spec.design_parameters is None:
            return {}
        return self.spec.design_parameters(self.config)

    def design_prior(self):
        """The spec's :class:`~vibrogym.envs.contracts.DesignPrior` (or None)."""
        return self.spec.design_prior

    def evaluation_hints(self, i: int = 0) -> EvaluationHints:
        """See :meth:`BatchedCore.evaluation_hints`: the spec's scoring; the excitation ends
        with the last impulse, random force or parameter change of copy ``i``'s episode; the
        natural frequencies are those of the model it runs now."""
        ends = [self.excitation.end_time(i)]
        if self.spec.changes:
            changes = self.change_step[i]
            if changes.size:
                ends.append(max(changes.max(), 0) * self.dt)
        sc, hook = self.spec.scoring, self.spec.mode_freqs_hz
        return EvaluationHints(
            output_keys=sc.keys,
            command_key=self.spec.command_key,
            command_limit=self.action_scale,
            output_names=sc.names,
            output_units=sc.units,
            command_names=sc.command_names,
            excitation_end_s=float(max(ends)),
            mode_freqs_hz=None if hook is None else hook(self.config, self.entry(i)),
            settling_floor=sc.settling_floor,
        )

    # -- privileged interface (bounds only: see vibrogym.envs.adapters.OracleAccess) -------
    def oracle_params(self, i: int = 0) -> dict:
        """PRIVILEGED. Copy ``i``'s true parameter values now (the spec's units)."""
        return {name: float(self.param_values[i, j]) for j, name in enumerate(self._names)}

    def _values(self, i: int, params: dict) -> tuple:
        check_keys("oracle parameters", params, set(self._names))
        merged = {**self.oracle_params(i), **params}
        return tuple(
            check_range(p.name, merged[p.name], p.low, p.high, p.unit) for p in self.spec.parameters
        )

    def oracle_model(self, i: int = 0, all_outputs: bool = False, **params):
        """PRIVILEGED. The simulation's discrete model (exact ZOH at ``dt``; physical units)
        at copy ``i``'s true parameters or at ``params``: the measured outputs, or all of the
        model's outputs with ``all_outputs``. The env samples it as
        :meth:`~vibrogym.plants.linear.DiscreteModel.sampled`."""
        rows = slice(None) if all_outputs else slice(0, self.p)
        return self._build(self._values(i, params)).discrete(self.dt, rows)

    def oracle_performance_model(self, i: int = 0, **params):
        """PRIVILEGED. :meth:`oracle_model` with the outputs the reward weighs."""
        return self._build(self._values(i, params)).discrete(self.dt, list(self.cost_rows))

    def oracle_state_map(self, old: dict, new: dict) -> np.ndarray:
        """PRIVILEGED. ``(nx, nx)`` map of the state at a parameter change from the values
        ``old`` to ``new`` (dicts as :meth:`oracle_params`, completed by copy 0's), the map
        the simulation applies (the spec's ``carry_state``)."""
        a, b = (self._build(self._values(0, v)) for v in (old, new))
        return self._carry(a, b, np.zeros(self.nx))
