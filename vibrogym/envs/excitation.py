"""Shared per-copy bookkeeping of the envs: event schedules, excitation forces, observation windows.

Every vibrogym core needs the same three pieces, written here once (arrays with a leading
copy axis ``n``, STYLE.md habit 2):

* :class:`EventSchedule`: per-copy step indices of scheduled events (impulses, payload
  changes, force steps, the edges of a random-force window) and the count of event-free
  steps ahead, so a core's hot path skips all event bookkeeping on the steps between events;
* :class:`ForceExcitation`: the scalar excitation force of the structural envs (tip
  impulses and the low-pass filtered random force of :mod:`vibrogym.envs.scenario`), written
  straight into the force column of a core's stacked input row;
* :class:`ObservationWindow`: the last ``obs_window`` measured samples, float32, with the
  measurement noise added on the way in.

Step-index conventions (all envs): an event at step ``k`` acts on the step that *starts* at
``k`` (time ``k dt``); an impulse at time ``t`` is the force ``amplitude / dt`` held over the
step starting at ``round(t / dt)``; the random force is active on the steps ``start <= k <
stop`` of its window.
"""

from __future__ import annotations

import numpy as np

from vibrogym.envs.scenario import Excitation, lowpass_coefficient

#: "No event ahead" (more steps than any episode has).
NEVER = 2**62


def grow_columns(arr: np.ndarray, width: int, fill) -> np.ndarray:
    """``arr`` with its axis 1 padded by ``fill`` to at least ``width`` entries (or ``arr``)."""
    if arr.shape[1] >= width:
        return arr
    pad = np.full((arr.shape[0], width - arr.shape[1]) + arr.shape[2:], fill, dtype=arr.dtype)
    return np.concatenate([arr, pad], axis=1)


class EventSchedule:
    """Named tables of per-copy event steps ``(n, e)`` (``-1``: no event) and a quiet counter.

    ``quiet`` is the number of coming steps on which no copy has any event; a core counts it
    down once per step, and on a step where it is 0 (some copy has an event) handles its
    tables and calls :meth:`recount` after advancing ``k``.
    """

    def __init__(self, num_envs: int):
        self.num_envs = int(num_envs)
        self.tables: dict[str, np.ndarray] = {}
        self.quiet = NEVER

    def table(self, name: str) -> np.ndarray:
        """The ``(n, e)`` step table ``name`` (empty until set)."""
        if name not in self.tables:
            self.tables[name] = np.full((self.num_envs, 0), -1, dtype=np.int64)
        return self.tables[name]

    def set(self, name: str, idx, steps) -> None:
        """Give copies ``idx`` the event steps ``steps`` (a list of ints) in table ``name``."""
        tab = grow_columns(self.table(name), len(steps), -1)
        tab[idx] = -1
        if len(steps):
            tab[idx, : len(steps)] = steps
        self.tables[name] = tab

    def due(self, name: str, k: np.ndarray) -> np.ndarray:
        """Boolean ``(n, e)``: the events of table ``name`` at each copy's step ``k``."""
        return self.table(name) == k[:, None]

    def recount(self, k: np.ndarray) -> None:
        """Recompute :attr:`quiet` for the copies now at steps ``k`` (after a reset or event)."""
        parts = [(t - k[:, None]).ravel() for t in self.tables.values() if t.size]
        if not parts:  # no events at all (the usual AMB reset): nothing to count
            self.quiet = NEVER
            return
        ahead = np.concatenate(parts)
        ahead = ahead[ahead >= 0]
        self.quiet = int(ahead.min()) if ahead.size else NEVER


class ForceExcitation:
    """The scalar excitation force of ``n`` copies: tip impulses plus a filtered random force.

    Random force (per copy, from :func:`~vibrogym.envs.scenario.parse_excitation`): the
    first-order low-pass ``r_k = a r_{k-1} + sqrt(1 - a^2) e_k`` of standard normals ``e_k``
    (unit variance after the filter), ``a = exp(-2 pi f_c dt)``, times ``std`` while the
    window is active. The filter runs on every step from the reset on (also outside the
    window), so the force does not depend on how the window is placed in the noise stream.

    The impulse steps and the window edges live in the core's :class:`EventSchedule`
    (tables ``"impulse"``, ``"random_edge"``), so between events :meth:`write` only runs the
    random filter (if any copy has one) and otherwise touches nothing.
    """

    def __init__(self, num_envs: int, dt: float, schedule: EventSchedule):
        n = int(num_envs)
        self.dt = float(dt)
        self.schedule = schedule
        self.impulse_force = np.zeros((n, 0))
        self.random_window = np.zeros((n, 2), dtype=np.int64)  # [start, stop) steps
        self.random_std = np.zeros(n)
        self.random_pole = np.zeros(n)
        self.random_gain = np.ones(n)
        self.random_state = np.zeros(n)
        self._std_now = np.zeros(n)  # random_std while the window is active, else 0
        self.random_any = False

    @property
    def impulse_step(self) -> np.ndarray:
        """``(n, e)`` start steps of the impulses (``-1``: none)."""
        return self.schedule.table("impulse")

    def reset(self, idx, exc: Excitation) -> None:
        """Install the excitation ``exc`` for copies ``idx`` (their step counters restart at 0)."""
        dt = self.dt
        self.schedule.set("impulse", idx, [int(round(t / dt)) for t, _ in exc.impulses])
        self.impulse_force = grow_columns(self.impulse_force, len(exc.impulses), 0.0)
        self.impulse_force[idx] = 0.0
        for j, (_, amp) in enumerate(exc.impulses):
            self.impulse_force[idx, j] = amp / dt
        if exc.random is None:
            self.random_window[idx] = 0
            self.random_std[idx] = 0.0
            self.random_pole[idx] = 0.0
            edges = []
        else:
            start, stop, std, cutoff = exc.random
            window = (int(round(start / dt)), int(round(stop / dt)))
            self.random_window[idx] = window
            self.random_std[idx] = std
            self.random_pole[idx] = lowpass_coefficient(cutoff, dt)
            edges = list(window) if window[1] > window[0] else []
        self.schedule.set("random_edge", idx, edges)
        self.random_gain = np.sqrt(1 - self.random_pole * self.random_pole)
        self.random_state[idx] = 0.0
        active0 = (self.random_window[idx, 0] == 0) & (self.random_window[idx, 1] > 0)
        self._std_now[idx] = np.where(active0, self.random_std[idx], 0.0)
        self.random_any = bool((self.random_window[:, 1] > self.random_window[:, 0]).any())

    def write(
        self, k: np.ndarray, event: bool, innovation: np.ndarray, out: np.ndarray, out_zero: bool
    ) -> bool:
        """Write the force of the step starting at ``k`` into ``out`` ((n,), may be strided).

        ``event``: some copy has an event on this step (the schedule's ``quiet`` is 0); ``innovation``:
        the (n,) standard normals of the random filter times :attr:`random_gain` (the core
        scales the whole noise row in one product); ``out_zero``: ``out`` is known to hold
        zeros. Returns whether ``out`` is all zero afterwards (then it was not touched).
        """
        if event:
            if self.random_any:  # window edges are events: refresh the active std
                on = (k >= self.random_window[:, 0]) & (k < self.random_window[:, 1])
                self._std_now = np.where(on, self.random_std, 0.0)
            hit = self.impulse_step == k[:, None]
            impulse = hit.any()
        else:
            impulse = False
        if self.random_any:
            r = np.multiply(self.random_state, self.random_pole, out=self.random_state)
            r += innovation
            np.multiply(r, self._std_now, out=out)
            if impulse:
                out += (self.impulse_force * hit).sum(axis=1)
            return False
        if impulse:
            np.sum(self.impulse_force * hit, axis=1, out=out)
            return False
        if not out_zero:
            out.fill(0.0)
        return True

    def end_time(self, i: int) -> float:
        """Time (s) after which copy ``i`` gets no more excitation force (0 if none)."""
        k = self.impulse_step[i][self.impulse_step[i] >= 0]
        ends = [(k.max() + 1) * self.dt] if k.size else [0.0]
        if self.random_std[i] > 0:
            ends.append(self.random_window[i, 1] * self.dt)
        return float(max(ends))


class ObservationWindow:
    """The last ``window`` measured samples of ``p`` signals per copy, float32, oldest first,
    and optionally the last ``window`` applied actions of ``actions`` entries.

    :attr:`obs` is the ``(n, window * p)`` observation of all copies (a view of the buffer,
    valid until the next step; :func:`vibrogym.envs.functional.push_window` appends a sample).

    Action history (``actions = m > 0``, the linear envs' ``obs_actions=True``): :attr:`abuf`
    ``(n, window, m)`` float32 holds the normalised, clipped actions of the last ``window``
    steps, oldest first; :meth:`push_actions` appends the action of the step being taken, so
    after ``k`` steps the newest row is the action of step ``k`` (the one that produced the
    newest sample) and rows older than the reset are zeros. :attr:`actions` is its
    ``(n, window * m)`` view (None without it).
    """

    def __init__(self, num_envs: int, window: int, p: int, actions: int = 0):
        self.window, self.p, self.m = int(window), int(p), int(actions)
        self.buf = np.zeros((int(num_envs), self.window, self.p), dtype=np.float32)
        self.abuf = (
            np.zeros((int(num_envs), self.window, self.m), dtype=np.float32) if self.m else None
        )
        self._make_views()

    def _make_views(self) -> None:
        self.obs = self.buf.reshape(self.buf.shape[0], self.window * self.p)
        self.last = self.buf[:, -1]
        abuf = getattr(self, "abuf", None)
        self.actions = None if abuf is None else abuf.reshape(abuf.shape[0], self.window * self.m)

    def __getstate__(self):
        return {k: v for k, v in self.__dict__.items() if k not in ("obs", "last", "actions")}

    def __setstate__(self, state):
        self.__dict__.update({"m": 0, "abuf": None, **state})  # (pickles from before abuf)
        self._make_views()

    def reset(self, idx, y: np.ndarray) -> None:
        """Start copies ``idx`` with zeros and the noise-free sample ``y`` ((k, p)) last (and
        an action history of zeros)."""
        self.buf[idx] = 0.0
        self.buf[idx, -1] = y
        if self.abuf is not None:
            self.abuf[idx] = 0.0

    def push_actions(self, action: np.ndarray) -> None:
        """Append the applied actions ``action`` ((n, m) or, for one copy, (m,); normalised,
        in [-1, 1]) of the step being taken to every copy's action history (rounded to
        float32; a no-op without one)."""
        abuf = self.abuf
        if abuf is None:
            return
        if self.window > 1:
            abuf[:, :-1] = abuf[:, 1:]
        abuf[:, -1] = action
